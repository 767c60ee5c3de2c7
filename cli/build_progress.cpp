#include "cli/build_progress.h"

#include "cli/build.h"

#include <unistd.h>

#include <iomanip>
#include <iostream>
#include <sstream>

namespace dmap::cli {

namespace {
/// A build shorter than this prints nothing (small inputs stay silent).
constexpr double kQuietSeconds = 1.0;
} // namespace

BuildProgress::BuildProgress(std::string command, bool quiet)
    : mCommand(std::move(command)), mActive(!quiet), mTty(!quiet && isatty(2)), mStart(std::chrono::steady_clock::now()) {
    if (mActive)
        setStageListener([this](const std::string& o, const std::string& s, double t) { stage(o, s, t); });
}

BuildProgress::~BuildProgress() {
    if (!mActive) return;
    setStageListener({});
    if (mLineOpen) std::cerr << "\r" << std::string(78, ' ') << "\r" << std::flush;
}

void BuildProgress::stage(const std::string& object, const std::string& name, double seconds) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - mStart).count();
    if (elapsed < kQuietSeconds) return;
    std::ostringstream line;
    line << "dmap " << mCommand << ": " << object << ": " << name << " " << std::fixed << std::setprecision(2) << seconds
         << " s (" << std::setprecision(1) << elapsed << " s so far)";
    if (mTty) {
        std::cerr << "\r" << std::left << std::setw(78) << line.str().substr(0, 78) << std::flush;
        mLineOpen = true;
    } else {
        std::cerr << line.str() << "\n";
    }
}

} // namespace dmap::cli
