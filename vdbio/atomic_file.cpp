#include "vdbio/atomic_file.h"

#include "core/base/errors.h"

#include <atomic>
#include <system_error>
#include <unistd.h>

namespace dmap {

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
}

AtomicFile::~AtomicFile() {
    if (!mDone) {
        std::error_code ec;
        std::filesystem::remove(mTemp, ec);
    }
}

void AtomicFile::commit() {
    std::error_code ec;
    std::filesystem::rename(mTemp, mTarget, ec);
    if (ec) throw UserError(mTarget.string() + ": cannot replace the file: " + ec.message());
    mDone = true;
}

} // namespace dmap
