// The front end's (build/dmap) definitions of the functions that need libopenvdb
// (commands.h): each hands the whole command over to the full program,
// dmap-openvdb in this program's folder, by execv with main()'s argv unchanged.
// They are reached before the command has written anything (outputs, reports),
// so the full program runs the command from the start and its exit status is the
// command's. Linking these instead of the real ones keeps libopenvdb, whose
// loading costs ~67 ms at start-up, out of this program (docs/performance.md).
#include "commands.h"

#include "core/errors.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace dmap::cli {

const bool kFullProgram = false;

namespace {

[[noreturn]] void handOver() {
    std::error_code ec;
    const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (ec) throw UserError("cannot find this program's folder through /proc/self/exe (" + ec.message() + ")");
    const std::filesystem::path full = self.parent_path() / "dmap-openvdb";
    execv(full.c_str(), mainArgv); // returns only on failure
    throw UserError(full.string() + ": cannot run the full dmap program (" + std::strerror(errno) +
                    "); convert, info and render of inputs that need OpenVDB run there, and " + self.filename().string() +
                    " expects it in its own folder");
}

} // namespace

int runConvert(const ConvertArgs&) { handOver(); }

int runInfo(const InfoArgs&) { handOver(); }

std::vector<RenderObject> buildRenderObjects(const RenderArgs&, Scene&, nlohmann::json&, Stages&) { handOver(); }

std::vector<DirectGrid> readVdbWithOpenVdb(const std::filesystem::path&, Encoding,
                                           const std::function<bool(const DirectGrid&)>&, double&) {
    handOver();
}

} // namespace dmap::cli
