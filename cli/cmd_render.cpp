// dmap render: scene / grid / mesh / mask -> EXR (+ PNG preview, report).
//
// Scene objects are built in memory (vdbio/build.h) and converted to NanoVDB for
// the marcher (buildRenderObjects, render_openvdb.cpp); .vdb/.nvdb inputs render
// every level-set grid (or --grid NAME), .nvdb Fp16/Fp8 grids as they are stored.
// Shared by both programs: nothing here needs libopenvdb (commands.h).
#include "commands.h"

#include "core/errors.h"
#include "core/huge_pages.h"
#include "render/renderer.h"
#include "vdbio/exr_io.h"
#include "vdbio/nvdb_file.h"
#include "vdbio/png_io.h"
#include "vdbio/vdb_direct.h"

#include <tbb/global_control.h>
#include <tbb/task_scheduler_observer.h>

#include <malloc.h>
#include <unistd.h>

#include <climits>
#include <cstdint>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <optional>
#include <memory>
#include <sstream>

namespace dmap::cli {
namespace {

using Clock = std::chrono::steady_clock;
using json = nlohmann::json;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::vector<std::string> split(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, sep)) out.push_back(item);
    return out;
}

double number(const std::string& s, const std::string& flag) {
    try {
        size_t n = 0;
        const double v = std::stod(s, &n);
        if (n == s.size() && std::isfinite(v)) return v;
    } catch (const std::exception&) {
    }
    throw UserError(flag + ": \"" + s + "\" is not a finite number");
}

Vec3d parseVec(const std::string& s, const std::string& flag) {
    const auto p = split(s, ',');
    if (p.size() != 3) throw UserError(flag + " \"" + s + "\" needs three numbers X,Y,Z");
    return Vec3d(number(p[0], flag), number(p[1], flag), number(p[2], flag));
}

std::pair<int, int> parseRes(const std::string& s) {
    const auto p = split(s, 'x');
    if (p.size() == 2) {
        const double w = number(p[0], "--res"), h = number(p[1], "--res");
        if (w >= 1 && h >= 1 && w <= 65536 && h <= 65536 && w == std::floor(w) && h == std::floor(h)) return {int(w), int(h)};
    }
    throw UserError("--res \"" + s + "\" must be WxH with integers 1..65536, e.g. 1920x1080");
}

AovFlags parseAov(const std::string& s) {
    AovFlags f;
    for (const auto& a : split(s, ',')) {
        if (a == "depth") f.depth = true;
        else if (a == "normal") f.normal = true;
        else if (a == "error") f.error = true;
        else if (a == "irregular") f.irregular = true;
        else if (!a.empty()) throw UserError("--aov \"" + a + "\" is unknown; valid: depth, normal, error, irregular");
    }
    return f;
}

std::string lowerExt(const std::filesystem::path& p) {
    std::string e = p.extension().string();
    std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return e;
}

void checkOutputPath(const std::filesystem::path& p, const std::string& ext, const std::string& flag) {
    if (lowerExt(p) != ext) throw UserError(flag + " " + p.string() + ": the file name must end in " + ext);
    const auto dir = p.parent_path().empty() ? std::filesystem::path(".") : p.parent_path();
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) throw UserError(p.string() + ": folder " + dir.string() + " does not exist");
    if (std::filesystem::is_directory(p, ec)) throw UserError(p.string() + ": is a folder, not a file");
}

/// Every level-set grid of a .vdb / .nvdb file (or the one named by --grid).
std::vector<RenderObject> loadGridFile(const RenderArgs& a, const SceneObject& proto, Stages& stages) {
    std::vector<RenderObject> out;
    double convertSeconds = 0.0;
    const auto t0 = Clock::now();
    std::string names;
    auto note = [&](const std::string& n, const std::string& type, const std::string& cls) {
        names += (names.empty() ? "" : ", ") + n + " (" + type + ", " + cls + ")";
    };
    Encoding vdbEncoding = a.build.encoding ? *a.build.encoding : Encoding::Float;
    if (vdbEncoding == Encoding::Half) vdbEncoding = Encoding::Float;
    // Which grids are rendered: every level set, or the one --grid names.
    auto wanted = [&](const std::string& name, bool levelSet) { return a.grid.empty() ? levelSet : name == a.grid; };
    // A wanted float grid is rendered; it must have uniform voxels.
    auto take = [&](const DirectGrid& g) {
        if (!wanted(g.name, g.gridClass == kLevelSetClass)) return false;
        if (!g.uniformVoxels)
            throw UserError(a.input.string() + ": grid \"" + g.name + "\" has non-uniform voxels; dmap renders uniform voxels only");
        return true;
    };
    auto add = [&](NanoHandle h, const std::string& name, std::shared_ptr<LazyLeaves> lazy = nullptr) {
        SceneObject so = proto;
        so.name = name;
        out.push_back(prepareObject(std::move(h), so, std::move(lazy)));
    };
    if (gridFileKind(a.input) == GridFileKind::Vdb) {
        // Float .vdb (the default): decoded straight into NanoVDB by the direct
        // reader (vdbio/vdb_direct.h), so "read" holds it all and "to_nano" is 0.
        // fp16/fp8 and files the direct reader declines take OpenVDB's reader +
        // toNano, which converts only the grids take() accepts. Leaves are decoded
        // as rays reach them (core/lazy_leaves.h): a view of a closed surface
        // reaches about a third of them.
        std::optional<std::vector<DirectGrid>> grids;
        if (vdbEncoding == Encoding::Float) grids = readVdbDirect(a.input, true, true);
        if (!grids) grids = readVdbWithOpenVdb(a.input, vdbEncoding, take, convertSeconds);
        for (auto& g : *grids) {
            note(g.name, g.valueType, g.gridClass);
            if (g.nano && take(g)) add(std::move(*g.nano), g.name, g.lazy); // (take() holds for what OpenVDB's path converted)
        }
    } else {
        for (auto& h : readNvdb(a.input)) {
            const auto* m = h.gridMetaData();
            const std::string name = m->shortGridName();
            note(name, nanovdb::toStr(m->gridType()), nanovdb::toStr(m->gridClass()));
            const bool floaty = m->gridType() == nanovdb::GridType::Float || m->gridType() == nanovdb::GridType::Fp16 ||
                                m->gridType() == nanovdb::GridType::Fp8;
            if (!floaty || !wanted(name, m->gridClass() == nanovdb::GridClass::LevelSet)) continue;
            add(std::move(h), name);
        }
    }
    stages.emplace_back("read", since(t0) - convertSeconds);
    stages.emplace_back("to_nano", convertSeconds);
    if (out.empty())
        throw UserError(a.input.string() + ": no " +
                        (a.grid.empty() ? std::string("float level-set grid") : "float grid named \"" + a.grid + "\"") +
                        "; grids in the file: " + (names.empty() ? "none" : names));
    return out;
}

json errorJson(const ObjectStats& o) {
    json j;
    j["name"] = o.name;
    j["hits"] = o.hits;
    if (o.analytic && o.hits > 0) {
        j["normal_error_deg"] = {{"mean", o.normalErrorDeg.mean}, {"p95", o.normalErrorDeg.p95}, {"max", o.normalErrorDeg.max}};
        j["hit_error_voxels"] = {{"mean", o.hitErrorMeanVoxels}, {"max", o.hitErrorMaxVoxels}};
    } else {
        j["normal_error_deg"] = nullptr;
        j["hit_error_voxels"] = nullptr;
    }
    j["irregular_fraction"] = o.hits > 0 ? double(o.irregular) / double(o.hits) : 0.0;
    return j;
}

std::string fmt(const Vec3d& v) {
    std::ostringstream s;
    s << v[0] << "," << v[1] << "," << v[2];
    return s.str();
}

} // namespace

/// Huge pages for malloc; blocks up to 32 MiB (glibc's largest mmap threshold)
/// from the heap and no trimming, so memory freed by one stage (the OpenVDB tree
/// after its NanoVDB conversion) serves the next instead of fresh pages, which
/// cost 1.7-3 ms per MiB on first touch on the benchmark machine
/// (core/huge_pages.h, docs/performance.md).
constexpr const char* kMallocTunables =
    "glibc.malloc.hugetlb=1:glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=17179869184";

/// Heap grown once, untouched, and marked for transparent huge pages by
/// tuneMallocInProcess(): more than a 4K render's main-thread buffers need.
constexpr size_t kHugeHeapBytes = size_t(1) << 30;

/// The pads below, kept (volatile: an allocation never used may be optimised away).
void* volatile gHeapPad = nullptr;
thread_local void* volatile gWorkerHeapPad = nullptr;

/// Grows the calling thread's malloc heap by one untouched block of `bytes`
/// (malloc, then free: its header is the only page it touches), then takes the
/// rest of the huge page the heap's free top starts in with `pad`, a block never
/// written, so the next allocation starts on a huge page boundary. A chunk of
/// request n spans n + 8 rounded up to 16 bytes from its 16-byte header: n = gap
/// - 24 ends the pad (and puts the next header) 16 bytes before the boundary.
/// Returns that boundary, or 0 if the block could not be allocated.
uintptr_t growHeapToHugePage(size_t bytes, void* volatile& pad) {
    void* volatile grow = std::malloc(bytes); // volatile: kept by the optimiser
    if (!grow) return 0;
    const uintptr_t top = reinterpret_cast<uintptr_t>(grow); // where the heap's free top starts
    std::free(grow);
    const uintptr_t aligned = hugePageCeil(top);
    if (aligned - top >= 64) pad = std::malloc(aligned - top - 24);
    return aligned;
}

/// kMallocTunables without restarting (a restart costs 60-100 ms of dynamic
/// linking here): blocks up to 32 MiB from the heap, no trimming, and the main
/// heap grown by kHugeHeapBytes of untouched memory marked for transparent huge
/// pages, which the main thread's later allocations (grid, image, rasters) reuse.
/// On the benchmark VM a 4 KiB page costs ~11 us on first touch, 20x a huge
/// page's cost per byte, and a 2 MiB range that already has a 4 KiB page mapped
/// stays at 4 KiB pages. So the heap is grown by one block (mmap disabled
/// meanwhile), whose header is the only page it touches, before it is marked; and
/// the rest of the huge page the heap's free top starts in is taken by a pad that
/// is never touched, so the next allocation starts on a huge page boundary.
/// (Before: 31 MiB blocks, each header a 4 KiB page in its own 2 MiB range, and
/// an unaligned start: ~1100 of the benchmark sphere's 2000 faults.)
bool tuneMallocInProcess() {
    if (mallopt(M_MMAP_THRESHOLD, 32 << 20) != 1 || mallopt(M_TRIM_THRESHOLD, INT_MAX) != 1) return false;
    mallopt(M_MMAP_MAX, 0); // the block from the heap, not mmap
    const uintptr_t aligned = growHeapToHugePage(kHugeHeapBytes, gHeapPad);
    mallopt(M_MMAP_MAX, 65536); // glibc's default
    if (!aligned) return false;
    const uintptr_t hi = reinterpret_cast<uintptr_t>(sbrk(0)); // (no trimming: the freed block stays)
    return adviseHugePages(reinterpret_cast<const void*>(aligned), hi - aligned);
}

/// glibc's thread arenas live in mmapped heaps of this size, aligned to it
/// (HEAP_MAX_SIZE on 64-bit: twice the largest mmap threshold).
constexpr uintptr_t kThreadHeapBytes = uintptr_t(64) << 20;
/// What a worker's heap is grown by at once (more than a worker of a 4K render
/// allocates; untouched memory costs nothing).
constexpr size_t kThreadHeapGrowBytes = size_t(24) << 20;

/// Marks each TBB worker's malloc arena for huge pages as the worker joins. A
/// worker allocates from its own arena (the EXR chunks of the bands it finishes,
/// the acceleration build's boxes, blosc's scratch), an mmapped heap that THP in
/// madvise mode leaves at 4 KiB pages: ~800 faults of ~11 us each on the
/// benchmark sphere. (One arena for all threads, M_ARENA_MAX 1, was measured
/// instead: blosc allocates per leaf, and the shared lock made the read 2x
/// slower.) As for the main heap, the rest of the huge page its top starts in is
/// taken by a pad never touched.
class HugePageWorkerHeaps final : public tbb::task_scheduler_observer {
public:
    HugePageWorkerHeaps() : mMainLo(reinterpret_cast<uintptr_t>(sbrk(0))) { observe(true); }
    ~HugePageWorkerHeaps() override { observe(false); }
    void on_scheduler_entry(bool worker) override {
        thread_local bool done = false;
        if (!worker || done) return;
        done = true;
        void* probe = std::malloc(64);
        if (!probe) return;
        const uintptr_t a = reinterpret_cast<uintptr_t>(probe);
        std::free(probe);
        if (a < mMainLo) return; // the main arena's heap (sbrk): tuneMallocInProcess's
        const uintptr_t heap = a & ~(kThreadHeapBytes - 1);
        if (::madvise(reinterpret_cast<void*>(heap), kThreadHeapBytes, MADV_HUGEPAGE) != 0) return;
        // A huge page needs its whole 2 MiB inside the heap's writable part, which
        // glibc grows 128 KiB at a time: grow it once (not given back:
        // tuneMallocInProcess's trim threshold), so the huge pages ahead of the
        // allocations are whole.
        growHeapToHugePage(kThreadHeapGrowBytes, gWorkerHeapPad);
    }

private:
    uintptr_t mMainLo;
};

/// The observer, for the whole process: workers outlive runRender, and a
/// deactivated observer's proxy stays with the workers that last saw it (which
/// LeakSanitizer reports). Volatile: the pointer is never read, and without it
/// the store, the object's only root, may be optimised away.
HugePageWorkerHeaps* volatile gWorkerHeaps = nullptr;

void reexecWithHugePages(int argc, char** argv) {
    if (std::getenv("GLIBC_TUNABLES")) return; // the user's choice, or already restarted
    bool render = false, convert = false;
    for (int i = 1; i < argc; ++i) {
        render |= std::strcmp(argv[i], "render") == 0;
        convert |= std::strcmp(argv[i], "convert") == 0;
    }
    if (!render && !convert) return;
    // render allocates its big buffers in the main thread (the NanoVDB buffer asks
    // for huge pages itself): tuning in place saves the restart (hyperfine: 788 vs
    // 834 ms on the benchmark sphere). convert's mesh and mask engines allocate in
    // worker threads, whose arenas only the tunables reach: restart.
    if (render && tuneMallocInProcess()) return;
    if (setenv("GLIBC_TUNABLES", kMallocTunables, 1) != 0) return;
    if (!kFullProgram && !render) return; // convert: the hand-over's execv passes it on, no restart here
    execv("/proc/self/exe", argv); // returns only on failure: carry on without
    unsetenv("GLIBC_TUNABLES");
}

int runRender(const RenderArgs& a) {
    const auto t0 = Clock::now();
    if (!gWorkerHeaps) gWorkerHeaps = new HugePageWorkerHeaps;
    const bool debug = !a.debugPixel.empty();
    if (!debug) checkOutputPath(a.output, ".exr", "-o");
    if (!a.png.empty()) checkOutputPath(a.png, ".png", "--png");
    const AovFlags aov = parseAov(a.aov);
    std::optional<std::pair<int, int>> res;
    if (!a.res.empty()) res = parseRes(a.res);
    if (!a.projection.empty() && a.projection != "perspective" && a.projection != "orthographic")
        throw UserError("--projection \"" + a.projection + "\" is unknown; valid: perspective, orthographic");
    std::optional<std::pair<int, int>> dbg;
    if (debug) {
        const auto p = split(a.debugPixel, ',');
        if (p.size() != 2) throw UserError("--debug-pixel \"" + a.debugPixel + "\" needs X,Y (pixel column and row)");
        dbg = std::make_pair(int(number(p[0], "--debug-pixel")), int(number(p[1], "--debug-pixel")));
    }

    // Objects.
    const InputKind kind = inputKind(a.input);
    Scene scene;
    std::vector<RenderObject> objects;
    json warnings = json::array();
    Stages stages;
    if (kind == InputKind::Grid) {
        std::error_code ec;
        if (!std::filesystem::is_regular_file(a.input, ec)) throw UserError(a.input.string() + ": no such file");
        objects = loadGridFile(a, SceneObject{}, stages);
    } else {
        objects = buildRenderObjects(a, scene, warnings, stages);
    }

    // Camera, image, lights: the scene's, then the flags.
    CameraSpec cam = scene.camera ? *scene.camera : CameraSpec{};
    if (!a.eye.empty()) cam.eye = parseVec(a.eye, "--eye");
    if (!a.lookAt.empty()) cam.lookAt = parseVec(a.lookAt, "--look-at");
    if (!a.up.empty()) cam.up = parseVec(a.up, "--up");
    if (a.fov) cam.fovDeg = *a.fov;
    if (!a.projection.empty()) cam.orthographic = a.projection == "orthographic";
    if (a.orthoWidth) cam.width = *a.orthoWidth;
    int width = scene.image.width, height = scene.image.height;
    if (res) std::tie(width, height) = *res;
    const Camera camera = makeCamera(cam, width, height, sceneBounds(objects));
    RenderSettings rs;
    rs.samples = a.samples ? *a.samples : scene.image.samples;
    rs.background = scene.image.background;
    for (const auto& l : scene.lights) {
        const double len = l.direction.length();
        if (!(len > 0.0)) throw UserError(a.input.string() + ": a light has a zero direction");
        rs.lights.push_back(Light{l.direction / len, l.color});
    }
    rs.aov = aov;
    rs.irregularFallback = !a.noIrregularFallback;

    if (dbg) {
        debugPixel(objects, camera, rs, dbg->first, dbg->second, std::cout);
        return 0;
    }

    rs.halfRgba = !a.floatOut && a.png.empty(); // the EXR's half RGBA is all that is kept
    // Half RGBA alone: each band of tiles goes to the EXR's ZIP compressor as soon
    // as it is done (on the worker that finished it, while its lines are in
    // cache), and no whole-image buffer is filled; the file is the same.
    const char* rgbaNames[4] = {"R", "G", "B", "A"};
    static_assert(kRenderBandLines == kExrZipLines, "a band of tiles is one EXR ZIP chunk");
    std::unique_ptr<ExrZipChunks> chunks;
    if (rs.halfRgba && !aov.depth && !aov.normal && !aov.error && !aov.irregular) {
        chunks = std::make_unique<ExrZipChunks>(width, height);
        rs.halfBands = [&chunks, &rgbaNames, width](int y0, int lines, const uint16_t* bits) {
            ExrImage band;
            band.width = width;
            band.height = lines;
            for (int c = 0; c < 4; ++c) band.channels.push_back({rgbaNames[c], nullptr, 4, true, bits + c});
            chunks->add(y0 / kExrZipLines, band, y0);
        };
    }
    const bool tty = !a.quiet && isatty(2);
    if (tty)
        rs.progress = [](double f) { std::cerr << "\rdmap render: " << int(f * 100.0 + 0.5) << "%" << std::flush; };
    const RenderResult rr = render(objects, camera, rs);
    if (tty) std::cerr << "\r                  \r";
    stages.emplace_back("render", rr.stats.seconds);

    // EXR.
    const auto tw = Clock::now();
    const RenderImage& img = rr.image;
    ExrImage ex;
    ex.width = img.width;
    ex.height = img.height;
    const bool half = !a.floatOut;
    for (int c = 0; c < 4; ++c) {
        if (rs.halfRgba) ex.channels.push_back({rgbaNames[c], nullptr, 4, true, chunks ? nullptr : img.rgbaHalf.data() + c});
        else ex.channels.push_back({rgbaNames[c], img.rgba.data() + c, 4, half});
    }
    if (aov.depth) ex.channels.push_back({"Z", img.depth.data(), 1, false});
    if (aov.normal) {
        ex.channels.push_back({"N.X", img.normal.data() + 0, 3, false});
        ex.channels.push_back({"N.Y", img.normal.data() + 1, 3, false});
        ex.channels.push_back({"N.Z", img.normal.data() + 2, 3, false});
    }
    if (aov.error) ex.channels.push_back({"error", img.error.data(), 1, false});
    if (aov.irregular) ex.channels.push_back({"irregular", img.irregular.data(), 1, true});
    ex.strings["software"] = std::string("dmap ") + DMAP_VERSION;
    ex.strings["dmapVersion"] = DMAP_VERSION;
    ex.strings["dmapInput"] = a.input.filename().string();
    std::ostringstream camText;
    camText << (camera.orthographic ? "orthographic" : "perspective") << " eye=" << fmt(camera.eye)
            << " look_at=" << fmt(camera.lookAt) << " up=" << fmt(camera.up)
            << (camera.orthographic ? " width=" + std::to_string(camera.orthoWidth) : " fov=" + std::to_string(camera.fovDeg));
    ex.strings["dmapCamera"] = camText.str();
    ex.floats["renderTime"] = float(rr.stats.seconds);
    ex.floats["dmapFovDeg"] = float(camera.fovDeg);
    ex.ints["samples"] = rs.samples;
    const int threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
    writeExr(a.output, ex, threads, chunks.get());
    if (!a.png.empty()) {
        const auto px = toSrgb8(img.rgba.data(), img.width, img.height);
        writePng(a.png, px.data(), img.width, img.height);
    }
    stages.emplace_back("write", since(tw));

    const double seconds = since(t0);
    json report;
    report["command"] = "render";
    report["input"] = a.input.string();
    report["output"] = a.output.string();
    report["dmap_version"] = DMAP_VERSION;
    report["threads"] = threads;
    report["seconds"] = seconds;
    report["render_seconds"] = rr.stats.seconds;
    report["width"] = img.width;
    report["height"] = img.height;
    report["samples"] = rs.samples;
    report["rays"] = rr.stats.rays;
    report["rays_per_second"] = rr.stats.seconds > 0 ? double(rr.stats.rays) / rr.stats.seconds : 0.0;
    report["camera"] = camText.str();
    json objs = json::array();
    for (size_t k = 0; k < rr.stats.objects.size(); ++k) {
        objs.push_back(errorJson(rr.stats.objects[k]));
        // Grids read with lazily decoded leaves: how many the rays reached.
        if (const auto& lazy = objects[k].lazyLeaves)
            objs.back()["leaves"] = {{"total", lazy->count()}, {"decoded", lazy->decodedCount()}};
    }
    report["objects"] = objs;
    json st = json::object();
    for (const auto& [k, v] : stages) st[k] = v;
    report["stages"] = st;
    report["warnings"] = warnings;
    if (!a.report.empty()) writeJsonReport(a.report, report);
    if (!a.quiet) {
        std::cerr << "dmap render: " << a.output.string() << " " << img.width << "x" << img.height << ", " << rs.samples
                  << " sample(s), " << rr.stats.rays << " rays in " << rr.stats.seconds << " s ("
                  << (rr.stats.seconds > 0 ? rr.stats.rays / rr.stats.seconds / 1e6 : 0.0) << " Mrays/s), total "
                  << seconds << " s\n";
        for (const auto& o : rr.stats.objects) {
            std::cerr << "  " << o.name << ": " << o.hits << " hits";
            if (o.analytic && o.hits) std::cerr << ", normal error mean " << o.normalErrorDeg.mean << " deg (p95 " << o.normalErrorDeg.p95
                                                << ", max " << o.normalErrorDeg.max << "), hit error mean " << o.hitErrorMeanVoxels
                                                << " vox (max " << o.hitErrorMaxVoxels << ")";
            std::cerr << ", irregular " << (o.hits ? double(o.irregular) / o.hits : 0.0) << "\n";
        }
    }
    return 0;
}

} // namespace dmap::cli
