// commands.h: the dmap subcommands; each returns the process exit status.
#pragma once

#include "vdbio/build.h"

#include <filesystem>
#include <optional>
#include <string>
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

int runConvert(const ConvertArgs& args);
int runRender(const RenderArgs& args);
/// For `render` and `convert`, unless GLIBC_TUNABLES is set: glibc's malloc with
/// transparent huge pages, heap-served blocks up to 32 MiB and no trimming. render
/// tunes it in place (mallopt, a pre-grown heap marked MADV_HUGEPAGE); convert
/// restarts the process once with GLIBC_TUNABLES (kMallocTunables in
/// cmd_render.cpp); returns if neither is possible. The grid,
/// NanoVDB buffer and image take ~43k page faults otherwise, a 1M-triangle mesh
/// conversion 171k (8.5k with huge pages; docs/performance.md).
void reexecWithHugePages(int argc, char** argv);
int runInfo(const InfoArgs& args);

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
