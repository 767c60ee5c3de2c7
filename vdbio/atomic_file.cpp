#include "vdbio/atomic_file.h"

#include "core/base/errors.h"

#include <atomic>
#include <csignal>
#include <cerrno>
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

namespace {

/// Whether two paths name one file: the same inode if both exist, else the same
/// normalised absolute path (symbolic links in the folders resolved).
bool sameFile(const std::filesystem::path& a, const std::filesystem::path& b) {
    std::error_code ec;
    if (std::filesystem::exists(a, ec) && std::filesystem::exists(b, ec)) return std::filesystem::equivalent(a, b, ec);
    const auto ca = std::filesystem::weakly_canonical(a, ec), cb = std::filesystem::weakly_canonical(b, ec);
    return ca == cb;
}

} // namespace

void checkOutputs(const std::vector<OutputFile>& outputs, const std::vector<std::filesystem::path>& inputs) {
    namespace fs = std::filesystem;
    for (size_t i = 0; i < outputs.size(); ++i) {
        const OutputFile& o = outputs[i];
        if (o.path == "-" && o.flag == "--report") continue;
        const std::string what = o.flag + " " + o.path.string();
        if (o.path.empty()) throw UserError(o.flag + ": the output path is empty");
        fs::path dir = o.path.parent_path();
        if (dir.empty()) dir = ".";
        std::error_code ec;
        if (!fs::is_directory(dir, ec)) throw UserError(what + ": the folder " + dir.string() + " does not exist");
        if (::access(dir.c_str(), W_OK | X_OK) != 0)
            throw UserError(what + ": the folder " + dir.string() + " is not writable (" + std::strerror(errno) + ")");
        const fs::file_status st = fs::status(o.path, ec);
        if (fs::exists(st) && !fs::is_regular_file(st))
            throw UserError(what + ": exists and is " +
                            (fs::is_directory(st) ? "a folder" : fs::is_fifo(st) ? "a FIFO" : fs::is_socket(st) ? "a socket" : "a device") +
                            "; outputs are regular files (an existing one is replaced whole)");
        for (const auto& in : inputs)
            if (sameFile(o.path, in)) throw UserError(what + ": is the input " + in.string() + "; it would be overwritten");
        for (size_t j = 0; j < i; ++j)
            if (outputs[j].path != "-" && sameFile(o.path, outputs[j].path))
                throw UserError(what + ": is also " + outputs[j].flag + "'s output; give each output its own file");
    }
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
