// dmap: the command-line program (commands.h). Parses
// arguments (CLI11), runs a subcommand, maps exceptions to exit codes: 0 success,
// 1 user error, 2 internal error.
#include "cli/commands.h"

#include "core/base/errors.h"
#include "vdbio/atomic_file.h"

#include <CLI/CLI.hpp>
#include <tbb/global_control.h>

#include <iostream>
#include <memory>

namespace {

void addInputFlags(CLI::App* c, dmap::cli::InputFlags& f) {
    c->add_option("--sign", f.sign, "mesh inputs: auto|flood|winding|unsigned");
    c->add_option("--mesh-engine", f.meshEngine, "mesh inputs: dmap (exact, default)|openvdb (meshToVolume)");
    c->add_option("--label", f.label, "mask inputs: one label value");
    c->add_option("--labels", f.labels, "mask inputs: A,B,... or all (one grid per label)");
    c->add_option("--threshold", f.threshold, "mask inputs: inside where value >= T");
    c->add_option("--method", f.method, "masks (files and a scene's mask sources): cesn (default)|cesn-paper|naive|gaussian|edt");
    c->add_option("--iterations", f.iterations, "mask inputs: relaxation iteration budget");
    c->add_option("--dims", f.dims, "raw masks: X,Y,Z");
    c->add_option("--spacing", f.spacing, "raw masks: SX,SY,SZ (world units)");
    c->add_option("--type", f.type, "raw masks: u8|u16|f32");
}

void addBuildFlags(CLI::App* c, dmap::BuildOptions& b, std::string& encoding) {
    c->add_option("--voxel-size", b.voxelSize, "voxel size in world units (overrides the scene)");
    c->add_option("--resolution", b.resolution, "voxels along the longest bounding-box side")->check(CLI::Range(1, 1 << 20));
    c->add_option("--half-width", b.halfWidth, "narrow-band half-width in voxels (default 3)");
    c->add_option("--encoding", encoding, "float|half (.vdb) or float|fp16|fp8 (.nvdb)");
}

} // namespace

int main(int argc, char** argv) {
    CLI::App app{"dmap: sparse narrow-band distance maps (OpenVDB level sets) and their renderer"};
    app.set_version_flag("--version", std::string("dmap ") + DMAP_VERSION);
    app.require_subcommand(1);
    int threads = 0;
    app.add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::Range(1, 4096));

    dmap::cli::ConvertArgs conv;
    std::string convEncoding;
    auto* c = app.add_subcommand("convert", "scene, mesh, mask or grid -> .vdb / .nvdb");
    c->add_option("input", conv.input, "scene .json, mesh, mask or grid file")->required();
    c->add_option("-o,--output", conv.output, "output .vdb or .nvdb")->required();
    c->add_option("--report", conv.report, "write a JSON report (\"-\" for stdout)");
    c->add_flag("--quiet", conv.quiet, "no summary on stderr");
    c->add_option("--threads", threads, "worker threads")->check(CLI::Range(1, 4096));
    addBuildFlags(c, conv.build, convEncoding);
    addInputFlags(c, conv.flags);

    dmap::cli::RenderArgs rend;
    std::string rendEncoding;
    auto* r = app.add_subcommand("render", "scene or grid file -> EXR image");
    r->add_option("inputs", rend.inputs, "scene .json, grid, mesh or mask files")->required();
    r->add_option("-o,--output", rend.output, "output .exr, or a pattern: {name}, {frame}, {frame:04d}")->required();
    r->add_option("--png", rend.png, "also write an sRGB PNG preview (a pattern like -o)");
    r->add_option("--frames", rend.frames, "frames A-B[:STEP] (overrides the scene's \"frames\")");
    r->add_option("--shard", rend.shard, "render shard I/N of the jobs (0 <= I < N), or slurm (job array)");
    r->add_flag("--skip-existing", rend.skipExisting, "leave frames whose outputs are complete and valid");
    r->add_option("--res", rend.res, "image size WxH");
    r->add_option("--samples", rend.samples, "samples per pixel (stratified)")->check(CLI::Range(1, 4096));
    r->add_option("--eye", rend.eye, "camera position X,Y,Z");
    r->add_option("--look-at", rend.lookAt, "camera target X,Y,Z");
    r->add_option("--up", rend.up, "camera up X,Y,Z");
    r->add_option("--fov", rend.fov, "horizontal field of view, degrees");
    r->add_option("--projection", rend.projection, "perspective|orthographic");
    r->add_option("--ortho-width", rend.orthoWidth, "orthographic horizontal extent, world units");
    r->add_option("--grid", rend.grid, "render only this grid of a .vdb/.nvdb");
    r->add_option("--aov", rend.aov, "extra EXR channels: depth (Z), normal (N.X/N.Y/N.Z), error (dmap.error), irregular (dmap.irregular)");
    r->add_option("--depth", rend.depth, "Z channel: ray (distance along the ray) or planar (along the view axis); misses 1e10")
        ->capture_default_str();
    r->add_flag("--float", rend.floatOut, "32-bit float RGBA instead of half");
    r->add_option("--report", rend.report, "write a JSON report (\"-\" for stdout)");
    r->add_option("--debug-pixel", rend.debugPixel, "trace one pixel X,Y serially and print its steps");
    r->add_flag("--quiet", rend.quiet, "no progress or summary on stderr");
    r->add_flag("--no-irregular-fallback", rend.noIrregularFallback, "keep central-difference normals at irregular hits");
    r->add_option("--threads", threads, "worker threads")->check(CLI::Range(1, 4096));
    addBuildFlags(r, rend.build, rendEncoding);
    addInputFlags(r, rend.flags);

    dmap::cli::SweepArgs sweep;
    bool noPlots = false;
    auto* sw = app.add_subcommand("sweep", "convert (and render) over the product of knob values: error against time");
    sw->add_option("input", sweep.input, "scene .json, mesh or mask file")->required();
    sw->add_option("-o,--output", sweep.output, "output folder (sweep.csv, plots, the runs' files)")->required();
    sw->add_option("--vary", sweep.vary, "KNOB=V1,V2,...: voxel-size, resolution, encoding, half-width, method, normals, samples, threads")
        ->required();
    sw->add_option("--repeat", sweep.repeat, "runs per setting; the median is kept (default 1)");
    sw->add_flag("--render", sweep.render, "also render each setting (implied by normals and samples)");
    sw->add_flag("--no-plots", noPlots, "write sweep.csv only");
    sw->add_flag("--quiet", sweep.quiet, "no progress on stderr");
    r->add_option("--normals", rend.normals, "every object's normals: distance|binary|gaussian7|gaussian13|gaussian19");

    dmap::cli::InfoArgs info;
    auto* i = app.add_subcommand("info", "describe the grids in a .vdb or .nvdb file");
    i->add_option("file", info.file, ".vdb or .nvdb file")->required();
    i->add_flag("--json", info.json, "print JSON");

    // A signal mid-write removes the file in flight; finished outputs stay.
    dmap::removeTemporariesOnSignals();
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e);
        return code == 0 ? 0 : 1;
    }

    try {
        std::unique_ptr<tbb::global_control> control;
        if (threads > 0)
            control = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));
        if (!convEncoding.empty()) conv.build.encoding = dmap::parseEncoding(convEncoding, "--encoding");
        if (!rendEncoding.empty()) rend.build.encoding = dmap::parseEncoding(rendEncoding, "--encoding");
        if (c->parsed()) return dmap::cli::runConvert(conv);
        if (r->parsed()) return dmap::cli::runRender(rend);
        if (i->parsed()) return dmap::cli::runInfo(info);
        if (sw->parsed()) {
            if (!noPlots) sweep.plotScript = dmap::cli::sweepPlotScript(argv[0]);
            return dmap::cli::runSweep(sweep);
        }
    } catch (const dmap::UserError& e) {
        std::cerr << "dmap: error: " << e.what() << "\n";
        return 1;
    } catch (const std::bad_alloc&) {
        // A request the estimates did not foresee: a resource error, not a defect.
        std::cerr << "dmap: error: ran out of memory (an allocation failed under this machine's or the process's "
                     "limit, ulimit -v); free memory, raise the limit or ask for a smaller grid\n";
        return 1;
    } catch (const std::exception& e) {
        std::cerr << "dmap: internal error: " << e.what() << "\n";
        return 2;
    }
    return 2;
}
