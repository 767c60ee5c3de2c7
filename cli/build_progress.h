// build_progress.h: the build stages of convert and render on stderr, for
// inputs large enough to need it. Once a build has run for a second, each stage
// that ends prints a line (a log) or refreshes one line (a terminal).
#pragma once

#include <chrono>
#include <string>

namespace dmap::cli {

/// Installs the stage listener (cli/build.h) for its scope; --quiet installs none.
class BuildProgress {
public:
    BuildProgress(std::string command, bool quiet);
    ~BuildProgress();
    BuildProgress(const BuildProgress&) = delete;
    BuildProgress& operator=(const BuildProgress&) = delete;

private:
    void stage(const std::string& object, const std::string& name, double seconds);
    std::string mCommand;
    bool mActive = false, mTty = false, mLineOpen = false;
    std::chrono::steady_clock::time_point mStart;
};

} // namespace dmap::cli
