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
    c->add_option("--sign", f.sign, "mesh inputs: auto|flood|winding|unsigned (default auto: flood for closed meshes, winding for open ones)");
    c->add_option("--mesh-engine", f.meshEngine, "mesh inputs: dmap (exact BVH distances; the default)|openvdb (meshToVolume)");
    c->add_option("--up-axis", f.upAxis, "meshes (files and a scene's mesh sources): y (the file's axes; default)|z (rotated (x,y,z)->(x,-z,y), as Blender imports a Y-up OBJ)");
    c->add_option("--label", f.label, "mask inputs: one label value (default: every voxel > 0 is inside)");
    c->add_option("--labels", f.labels, "mask inputs: A,B,... or all (one grid per label; default: one grid of every voxel > 0)");
    c->add_option("--threshold", f.threshold, "mask inputs: inside where value >= T (grey data; default: value > 0)");
    c->add_option("--method", f.method, "masks (files and a scene's mask sources): cesn (default)|auto|cesn-paper|naive|crossings|gaussian|edt");
    c->add_option("--iterations", f.iterations, "mask inputs: relaxation iteration budget (default 500)");
    c->add_option("--dims", f.dims, "raw masks: X,Y,Z voxel counts (required for .raw)");
    c->add_option("--spacing", f.spacing, "raw masks: SX,SY,SZ voxel spacing, world units (default 1,1,1)");
    c->add_option("--type", f.type, "raw masks: u8|u16|f32 (default u8)");
}

void addBuildFlags(CLI::App* c, dmap::BuildOptions& b, std::string& encoding) {
    c->add_option("--voxel-size", b.voxelSize, "voxel size in world units (default: the scene's, else 1; masks: their smallest spacing; meshes: 256 voxels across)");
    c->add_option("--resolution", b.resolution, "voxels along the longest bounding-box side (instead of --voxel-size)")->check(CLI::Range(1, 1 << 20));
    c->add_option("--half-width", b.halfWidth, "narrow-band half-width in voxels, 0.5-256 (default: the scene's, else 3)");
    c->add_option("--encoding", encoding, "float|half (.vdb) or float|fp16|fp8 (.nvdb) (default: the scene's, else float)");
}

} // namespace

int main(int argc, char** argv) {
    CLI::App app{"dmap: sparse narrow-band distance maps (OpenVDB level sets) and their renderer", "dmap"};
    app.set_version_flag("--version", std::string("dmap ") + DMAP_VERSION);
    app.require_subcommand(1);
    int threads = 0;
    app.add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::Range(1, 4096));

    dmap::cli::ConvertArgs conv;
    std::string convEncoding;
    auto* c = app.add_subcommand("convert", "scene, mesh, mask or grid -> .vdb / .nvdb");
    c->add_option("inputs", conv.inputs, "scene .json, mesh, mask or grid files (several: -o is a pattern with {name})")->required();
    c->add_option("-o,--output", conv.output, "output .vdb or .nvdb (written whole or not at all), or a pattern: {name}")->required();
    c->add_option("--shard", conv.shard, "convert shard I/N of the inputs (0 <= I < N), or slurm (the job array's task; default: every input)");
    c->add_flag("--skip-existing", conv.skipExisting, "leave outputs that exist and read back whole");
    c->add_option("--report", conv.report, "write a JSON report (\"-\" for stdout; default: none)");
    c->add_flag("--quiet", conv.quiet, "no summary on stderr");
    c->add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::Range(1, 4096));
    addBuildFlags(c, conv.build, convEncoding);
    addInputFlags(c, conv.flags);
    c->add_option("--grid", conv.flags.grids, "grid inputs: convert this grid (repeatable; default: every float level set)");
    c->add_option("--codec", conv.codec, ".nvdb outputs: NanoVDB's file codec none|zip|blosc (default: blosc when a grid is fp8 or fp16, else none)");
    c->add_option("--iso", conv.flags.iso, "grid inputs: fog volumes become the level set of this iso value (default: fog refused)");

    dmap::cli::RenderArgs rend;
    std::string rendEncoding;
    auto* r = app.add_subcommand("render", "scene or grid file -> EXR image");
    r->add_option("inputs", rend.inputs, "scene .json, grid, mesh or mask files")->required();
    r->add_option("-o,--output", rend.output, "output .exr, or a pattern: {name}, {frame}, {frame:04d}")->required();
    r->add_option("--png", rend.png, "also write an sRGB PNG preview (a pattern like -o; default: none)");
    r->add_option("--frames", rend.frames, "frames A-B[:STEP] (default: the scene's \"frames\", else one still)");
    r->add_option("--shard", rend.shard, "render shard I/N of the jobs (0 <= I < N), or slurm (the job array's task; default: every job)");
    r->add_flag("--skip-existing", rend.skipExisting, "leave frames whose outputs are complete and valid");
    r->add_option("--res", rend.res, "image size WxH (default: the scene's image, else 512x512)");
    r->add_option("--samples", rend.samples, "samples per pixel, stratified (default: the scene's, else 1)")->check(CLI::Range(1, 4096));
    r->add_option("--eye", rend.eye, "camera position X,Y,Z (default: the scene's, else framing every object)");
    r->add_option("--look-at", rend.lookAt, "camera target X,Y,Z (default: the scene's, else the objects' centre)");
    r->add_option("--up", rend.up, "camera up X,Y,Z (default: the scene's, else 0,1,0)");
    r->add_option("--fov", rend.fov, "horizontal field of view in degrees, (0, 179] (default: the scene's, else 30)");
    r->add_option("--projection", rend.projection, "perspective|orthographic (default: the scene's, else perspective)");
    r->add_option("--ortho-width", rend.orthoWidth, "orthographic horizontal extent, world units (default: the objects' extent)");
    r->add_option("--grid", rend.grid, "render only this grid of a .vdb/.nvdb (default: every level-set grid)");
    r->add_option("--aov", rend.aov, "extra EXR channels, comma-separated: depth (Z), normal (N.X/N.Y/N.Z), error (dmap_error.V), irregular (dmap_irregular.V) (default: none)");
    r->add_option("--depth", rend.depth, "Z channel: ray (distance along the ray) or planar (along the view axis); misses 1e10")
        ->capture_default_str();
    r->add_flag("--float", rend.floatOut, "32-bit float RGBA instead of half");
    r->add_option("--report", rend.report, "write a JSON report (\"-\" for stdout; default: none)");
    r->add_option("--debug-pixel", rend.debugPixel, "trace one pixel X,Y serially and print its steps");
    r->add_flag("--quiet", rend.quiet, "no progress or summary on stderr");
    r->add_flag("--no-irregular-fallback", rend.noIrregularFallback, "keep central-difference normals at irregular hits");
    r->add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::Range(1, 4096));
    addBuildFlags(r, rend.build, rendEncoding);
    addInputFlags(r, rend.flags);

    dmap::cli::SweepArgs sweep;
    bool noPlots = false;
    auto* sw = app.add_subcommand("sweep", "convert (and render) over the product of knob values: error against time");
    sw->add_option("input", sweep.input, "scene .json, mesh or mask file")->required();
    sw->add_option("-o,--output", sweep.output, "output folder (sweep.csv, plots, the runs' files)")->required();
    sw->add_option("--vary", sweep.vary, "KNOB=V1,V2,...: voxel-size, resolution, encoding, half-width, method, normals, samples, threads")
        ->required();
    sw->add_option("--repeat", sweep.repeat, "runs per setting, 1-100; the median is kept (default 1)");
    sw->add_flag("--render", sweep.render, "also render each setting (implied by normals and samples)");
    sw->add_flag("--no-plots", noPlots, "write sweep.csv only");
    sw->add_flag("--quiet", sweep.quiet, "no progress on stderr");
    r->add_option("--normals", rend.normals, "every object's normals: distance|binary|gaussian7|gaussian13|gaussian19 (default: each object's, else distance)");

    app.footer("Examples:\n"
               "  dmap convert scenes/fig3_torus.json -o torus.vdb --report torus.json\n"
               "  dmap render torus.vdb -o torus.exr --res 1920x1080 --aov depth,normal\n"
               "  dmap sweep scenes/fig1b_sphere_r3.json -o study --vary voxel-size=1,0.5 --vary encoding=float,fp8 --render\n"
               "Exit status: 0 done, 1 bad input or a refused request (nothing written), 2 an internal error.\n"
               "Documentation: docs/guide.md; the scene format: docs/scene-format.md.");
    c->footer("Examples:\n"
              "  dmap convert scenes/fig3_sphere.json -o sphere.vdb\n"
              "  dmap convert bunny.ply -o bunny.nvdb --resolution 256 --encoding fp8 --report bunny.json\n"
              "  dmap convert aal.nii.gz -o brain.vdb --labels all --method cesn\n"
              "  dmap convert assets/*.ply -o 'grids/{name}.vdb' --shard slurm --skip-existing");
    r->footer("Examples:\n"
              "  dmap render scenes/fig4_cube.json -o cube.exr --png cube.png\n"
              "  dmap render sphere.vdb -o sphere.exr --eye 0,0,120 --look-at 0,0,0 --fov 35 --aov depth --depth planar\n"
              "  dmap render scenes/animations/brain_orbit.json -o 'frames/{name}_{frame:04d}.exr' --shard slurm --skip-existing");
    sw->footer("Examples:\n"
               "  dmap sweep scenes/fig1b_sphere_r3.json -o sweep --vary voxel-size=1,0.5,0.25 --vary encoding=float,fp16,fp8 --render --repeat 3\n"
               "  dmap sweep scenes/fig10_brain.json -o brain --vary method=cesn,edt,gaussian --render");

    dmap::cli::InfoArgs info;
    auto* i = app.add_subcommand("info", "describe the grids in a .vdb or .nvdb file");
    i->add_option("file", info.file, ".vdb or .nvdb file")->required();
    i->add_flag("--json", info.json, "print JSON (default: text)");
    i->footer("Examples:\n  dmap info torus.vdb\n  dmap info bunny.nvdb --json");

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
