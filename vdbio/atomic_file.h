// atomic_file.h: write-to-temporary-then-rename, so a failed run leaves any
// earlier file untouched and no partial file behind.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace dmap {

class AtomicFile {
public:
    /// Prepares a hidden temporary path in the target's folder. Throws UserError
    /// if that folder does not exist or the target is a directory.
    explicit AtomicFile(std::filesystem::path target);
    ~AtomicFile(); ///< removes the temporary if commit() was not reached
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    const std::filesystem::path& tempPath() const { return mTemp; }
    const std::filesystem::path& target() const { return mTarget; }
    /// Renames the temporary onto the target (atomic on one file system).
    void commit();

private:
    std::filesystem::path mTarget, mTemp;
    bool mDone = false;
    int mSlot = -1; ///< this temporary's entry in the table the signal handler removes
};

/// An output a command will write, named by the flag that gave it.
struct OutputFile {
    std::string flag; ///< e.g. "-o", "--report"
    std::filesystem::path path;
};

/// Checks every output before any work, so no run fails after writing part of its
/// outputs: its folder exists and is writable, it is a regular file or nothing (not
/// a folder, device, FIFO or socket), it is none of the inputs, and no two outputs
/// name the same file. UserError naming the flag, the path and the problem. The
/// report path "-" (standard output) is skipped.
void checkOutputs(const std::vector<OutputFile>& outputs, const std::vector<std::filesystem::path>& inputs);

/// SIGINT, SIGTERM and SIGHUP remove every temporary still open (files being
/// written) and end the process with status 128 + the signal's number (130, 143,
/// 129): outputs already committed stay, the one in flight leaves nothing.
void removeTemporariesOnSignals();

} // namespace dmap
