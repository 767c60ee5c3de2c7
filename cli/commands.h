// commands.h: the dmap subcommands; each returns the process exit status.
#pragma once

#include "render/renderer.h"
#include "cli/build_options.h"
#include "vdbio/scene_file.h"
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
    std::string upAxis;            ///< empty: each mesh source's own ("y" for mesh files)
    std::optional<int> label;
    std::string labels;            ///< "A,B,..." or "all"
    std::optional<double> threshold;
    std::string method; ///< empty: the mask source's own (cesn for mask files)
    int iterations = -1;
    std::string dims, spacing, type = "u8"; ///< raw only
    std::vector<std::string> grids;  ///< grid inputs: the grids to convert (default: every level set)
    std::optional<double> iso;       ///< grid inputs: convert fog volumes' iso surfaces too
};

struct ConvertArgs {
    std::filesystem::path input, output, report;
    std::vector<std::filesystem::path> inputs; ///< the command line's; one: input
    std::string shard;                         ///< "I/N" or "slurm"; empty: every job
    bool skipExisting = false;                 ///< leave outputs that exist and read back whole
    std::string codec; ///< .nvdb: none|zip|blosc; empty: blosc when a grid is fp8/fp16, else none
    BuildOptions build;
    InputFlags flags;
    bool quiet = false;
};

/// dmap sweep: convert (and render) over the product of --vary values.
struct SweepArgs {
    std::filesystem::path input, output; ///< output: a folder
    std::vector<std::string> vary;       ///< "KNOB=V1,V2,..."
    int repeat = 1;
    bool render = false;                 ///< also render (implied by render knobs)
    bool quiet = false;
    std::filesystem::path plotScript;    ///< empty: no plots
};

struct InfoArgs {
    std::filesystem::path file;
    bool json = false;
};

/// dmap render: flags as strings where they need parsing ("1.5,1.5,2.5", "1920x1080").
struct RenderArgs {
    std::vector<std::filesystem::path> inputs;
    std::filesystem::path input;   ///< the input being rendered (one of inputs)
    std::filesystem::path output, png, report; ///< output and png: patterns (batch.h) until a job expands them
    std::string frames, shard;     ///< --frames A-B[:S], --shard I/N | slurm
    bool skipExisting = false;
    std::string res, eye, lookAt, up, aov, grid, projection, debugPixel;
    std::string depth = "ray"; ///< the Z channel: "ray" (distance along the ray) or "planar" (along the view axis)
    std::optional<double> fov, orthoWidth;
    std::optional<int> samples;
    bool floatOut = false;
    bool quiet = false;
    bool noIrregularFallback = false; ///< keep central differences at irregular hits
    std::string normals;           ///< --normals: every object's estimator (distance, binary, gaussian7|13|19)
    BuildOptions build;
    InputFlags flags;
};

/// Seconds per stage of a command, for its report.
using Stages = std::vector<std::pair<std::string, double>>;

int runConvert(const ConvertArgs& args);
int runRender(const RenderArgs& args);
int runInfo(const InfoArgs& args);
int runSweep(const SweepArgs& args);
/// sweep_plot.py: beside the source tree's cli/ (a build) or in ../share/dmap
/// from the program (an install); empty if neither exists.
std::filesystem::path sweepPlotScript(const char* argv0);

/// The pieces of s between the separators ("a,,b" -> "a", "", "b").
std::vector<std::string> splitOn(const std::string& s, char sep);

/// A JSON file (UserError naming it if it cannot be read or parsed).
nlohmann::json readJsonFile(const std::filesystem::path& path);

/// render of a scene, mesh or mask input, parsed into `scene`: builds its
/// objects for the renderer (stage "build"), reports their warnings (unless
/// --quiet) and adds them to `warnings`; source[k]: object k's scene object.
std::vector<RenderObject> buildRenderObjects(const RenderArgs& args, const Scene& scene, nlohmann::json& warnings,
                                             Stages& stages, std::vector<size_t>& source);

/// render of a .vdb file the direct reader declines, or re-encoded: every grid through OpenVDB's reader, described as the direct reader
/// describes them; the float grids `take` accepts are converted to NanoVDB in
/// `encoding` (Float, Fp16 or Fp8), their conversion time added to convertSeconds.
std::vector<DirectGrid> readVdbWithOpenVdb(const std::filesystem::path& path, Encoding encoding,
                                           const std::function<bool(const DirectGrid&)>& take, double& convertSeconds);

/// What INPUT is, by extension; throws UserError listing the valid kinds.
enum class InputKind { Scene, Grid, Mesh, Mask };
InputKind inputKind(const std::filesystem::path& input);

/// Turns INPUT into a scene: a scene file is parsed; a mesh, mask or grid file
/// becomes a one-object scene named "surface".
Scene sceneForInput(const std::filesystem::path& input, const InputFlags& flags);

/// The input file and every file its scene reads (mesh, mask and vdb sources): what
/// no output may overwrite.
std::vector<std::filesystem::path> inputFiles(const std::filesystem::path& input, const Scene& scene);

/// Writes JSON to `path` atomically ("-" writes to stdout).
void writeJsonReport(const std::filesystem::path& path, const nlohmann::json& report);

/// "dmap: warning: ..." on stderr.
void warn(const std::string& message);

} // namespace dmap::cli
