#include "vdbio/atomic_file.h"

#include "core/base/errors.h"

#include <atomic>
#include <csignal>
#include <cstring>
#include <system_error>
#include <unistd.h>

namespace dmap {
namespace {

/// Open temporaries, for the signal handler: fixed storage, so the handler reads
/// them without allocating (async-signal-safe). A slot is owned by one
/// AtomicFile; the handler reads its path only once `ready` is set after the path
/// is written, and `ready` is cleared before the slot is given back.
constexpr int kSlots = 64;
constexpr size_t kPathBytes = 4096;
char gTempPaths[kSlots][kPathBytes];
std::atomic<bool> gTempOwned[kSlots];
std::atomic<bool> gTempReady[kSlots];

int claimSlot(const std::filesystem::path& p) {
    const std::string s = p.string();
    if (s.size() >= kPathBytes) return -1;
    for (int i = 0; i < kSlots; ++i) {
        bool expected = false;
        if (gTempOwned[i].compare_exchange_strong(expected, true)) {
            std::memcpy(gTempPaths[i], s.c_str(), s.size() + 1);
            gTempReady[i].store(true);
            return i;
        }
    }
    return -1;
}

void releaseSlot(int i) {
    if (i < 0) return;
    gTempReady[i].store(false);
    gTempOwned[i].store(false);
}

extern "C" void removeTemporariesAndExit(int sig) {
    for (int i = 0; i < kSlots; ++i)
        if (gTempReady[i].load()) ::unlink(gTempPaths[i]);
    ::_exit(128 + sig);
}

} // namespace

void removeTemporariesOnSignals() {
    struct sigaction sa {};
    sa.sa_handler = removeTemporariesAndExit;
    sigemptyset(&sa.sa_mask);
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(sig, &sa, nullptr);
}

AtomicFile::AtomicFile(std::filesystem::path target) : mTarget(std::move(target)) {
    namespace fs = std::filesystem;
    if (mTarget.empty()) throw UserError("output path is empty");
    fs::path dir = mTarget.parent_path();
    if (dir.empty()) dir = ".";
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        throw UserError(mTarget.string() + ": the folder " + dir.string() + " does not exist");
    if (fs::is_directory(mTarget, ec))
        throw UserError(mTarget.string() + ": is a folder; give a file name");
    static std::atomic<int> counter{0};
    mTemp = dir / ("." + mTarget.filename().string() + ".tmp." + std::to_string(::getpid()) + "." +
                   std::to_string(counter++));
    mSlot = claimSlot(mTemp);
}

AtomicFile::~AtomicFile() {
    if (!mDone) {
        std::error_code ec;
        std::filesystem::remove(mTemp, ec);
    }
    releaseSlot(mSlot);
}

void AtomicFile::commit() {
    std::error_code ec;
    std::filesystem::rename(mTemp, mTarget, ec);
    if (ec) throw UserError(mTarget.string() + ": cannot replace the file: " + ec.message());
    mDone = true;
    releaseSlot(mSlot);
    mSlot = -1;
}

} // namespace dmap
