// commands.h: the dmap subcommands; each returns the process exit status.
//
// Two programs share this code (cli/CMakeLists.txt). dmap-openvdb is the complete
// program. dmap, the one users run, does not link libopenvdb (loading it costs
// ~67 ms at start-up): it renders .vdb files the direct reader takes and .nvdb
// files itself, and for everything else links handover.cpp, whose definitions of
// the functions marked "needs OpenVDB" below replace the process by dmap-openvdb
// (same folder, same argv) before anything is written.
#pragma once

#include "render/renderer.h"
#include "vdbio/build_options.h"
#include "vdbio/scene.h"
#include "vdbio/vdb_direct.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace dmap::cli {

/// Flags shared by inputs that are not scenes (meshes, masks).
struct InputFlags {
    std::string sign = "auto";
    std::string meshEngine = "dmap";
    std::optional<int> label;
    std::string labels;            ///< "A,B,..." or "all"
    std::optional<double> threshold;
    std::string method = "cesn";
    int iterations = -1;
    std::string dims, spacing, type = "u8"; ///< raw only
};

struct ConvertArgs {
    std::filesystem::path input, output, report;
    BuildOptions build;
    InputFlags flags;
    bool quiet = false;
};

struct InfoArgs {
    std::filesystem::path file;
    bool json = false;
};

/// dmap render: flags as strings where they need parsing ("1.5,1.5,2.5", "1920x1080").
struct RenderArgs {
    std::filesystem::path input, output, png, report;
    std::string res, eye, lookAt, up, aov, grid, projection, debugPixel;
    std::optional<double> fov, orthoWidth;
    std::optional<int> samples;
    bool floatOut = false;
    bool quiet = false;
    bool noIrregularFallback = false; ///< keep central differences at irregular hits
    BuildOptions build;
    InputFlags flags;
};

/// main()'s argv, which the front end hands over unchanged.
extern char** mainArgv;

/// true in dmap-openvdb; false in the front end, whose convert is always handed
/// over (handover.cpp), so it sets GLIBC_TUNABLES for dmap-openvdb to inherit
/// instead of restarting itself first.
extern const bool kFullProgram;

/// Seconds per stage of a command, for its report.
using Stages = std::vector<std::pair<std::string, double>>;

int runConvert(const ConvertArgs& args); ///< needs OpenVDB
int runRender(const RenderArgs& args);
int runInfo(const InfoArgs& args); ///< needs OpenVDB

/// render of a scene, mesh or mask input (needs OpenVDB): parses the input into
/// `scene`, builds its objects for the renderer (stage "build"), reports their
/// warnings (unless --quiet) and adds them to `warnings`.
std::vector<RenderObject> buildRenderObjects(const RenderArgs& args, Scene& scene, nlohmann::json& warnings,
                                             Stages& stages);

/// render of a .vdb file the direct reader declines, or re-encoded (needs
/// OpenVDB): every grid through OpenVDB's reader, described as the direct reader
/// describes them; the float grids `take` accepts are converted to NanoVDB in
/// `encoding` (Float, Fp16 or Fp8), their conversion time added to convertSeconds.
std::vector<DirectGrid> readVdbWithOpenVdb(const std::filesystem::path& path, Encoding encoding,
                                           const std::function<bool(const DirectGrid&)>& take, double& convertSeconds);

/// For `render` and `convert`, unless GLIBC_TUNABLES is set: glibc's malloc with
/// transparent huge pages, heap-served blocks up to 32 MiB and no trimming. render
/// tunes it in place (mallopt, a pre-grown heap marked MADV_HUGEPAGE); convert
/// restarts the process once with GLIBC_TUNABLES (kMallocTunables in
/// cmd_render.cpp; the front end only sets it, see kFullProgram); returns if
/// neither is possible. The grid,
/// NanoVDB buffer and image take ~43k page faults otherwise, a 1M-triangle mesh
/// conversion 171k (8.5k with huge pages; docs/performance.md).
void reexecWithHugePages(int argc, char** argv);

/// What INPUT is, by extension; throws UserError listing the valid kinds.
enum class InputKind { Scene, Grid, Mesh, Mask };
InputKind inputKind(const std::filesystem::path& input);

/// Turns INPUT into a scene: a scene file is parsed; a mesh, mask or grid file
/// becomes a one-object scene named "surface".
Scene sceneForInput(const std::filesystem::path& input, const InputFlags& flags);

/// Writes JSON to `path` atomically ("-" writes to stdout).
void writeJsonReport(const std::filesystem::path& path, const nlohmann::json& report);

/// "dmap: warning: ..." on stderr.
void warn(const std::string& message);

} // namespace dmap::cli
