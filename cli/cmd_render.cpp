// dmap render: scene / grid / mesh / mask -> EXR (+ PNG preview, report).
//
// Scene objects are built in memory (cli/build.h) and converted to NanoVDB for
// the marcher (buildRenderObjects, render_openvdb.cpp); .vdb/.nvdb inputs render
// every level-set grid (or --grid NAME), .nvdb Fp16/Fp8 grids as they are stored.
#include "cli/render_frame.h"

#include "core/base/errors.h"
#include "core/scene/animation.h"
#include "render/renderer.h"
#include "vdbio/exr_io.h"
#include "vdbio/nvdb_file.h"
#include "vdbio/png_io.h"
#include "vdbio/scene_file.h"
#include "vdbio/vdb_direct.h"

#include <tbb/global_control.h>

#include <unistd.h>

#include <cstdint>

#include <algorithm>
#include <chrono>
#include <cctype>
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

std::vector<std::string> split(const std::string& s, char sep) { return splitOn(s, sep); }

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
    // Exactly digits, one 'x', digits: "320x240x", "1e3x2" and " 64x64" are refused.
    const size_t x = s.find('x');
    auto digits = [](const std::string& t) {
        return !t.empty() && t.size() <= 5 && std::all_of(t.begin(), t.end(), [](unsigned char c) { return std::isdigit(c); });
    };
    if (x != std::string::npos && digits(s.substr(0, x)) && digits(s.substr(x + 1))) {
        const int w = std::stoi(s.substr(0, x)), h = std::stoi(s.substr(x + 1));
        if (w >= 1 && h >= 1 && w <= 65536 && h <= 65536) return {w, h};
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

} // namespace

void checkOutputPath(const std::filesystem::path& p, const std::string& ext, const std::string& flag) {
    if (lowerExt(p) != ext) throw UserError(flag + " " + p.string() + ": the file name must end in " + ext);
    const auto dir = p.parent_path().empty() ? std::filesystem::path(".") : p.parent_path();
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) throw UserError(p.string() + ": folder " + dir.string() + " does not exist");
    if (std::filesystem::is_directory(p, ec)) throw UserError(p.string() + ": is a folder, not a file");
}

namespace {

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
    auto add = [&](NanoHandle h, const std::string& name, std::shared_ptr<LazyLeaves> lazy = nullptr, const std::string& reference = {}) {
        SceneObject so = proto;
        so.name = name;
        out.push_back(prepareObject(std::move(h), so, std::move(lazy)));
        if (!reference.empty()) // render errors against the analytic shape the file names
            out.back().exact.emplace(parseShapeJson(reference, a.input.string() + ": grid \"" + name + "\" metadata dmap:reference"));
    };
    if (gridFileKind(a.input) == GridFileKind::Vdb) {
        // Float .vdb (the default): decoded straight into NanoVDB by the direct
        // reader (vdbio/vdb_direct.h), so "read" holds it all and "to_nano" is 0.
        // fp16/fp8 and files the direct reader declines take OpenVDB's reader +
        // toNano, which converts only the grids take() accepts. Leaves are decoded
        // as rays reach them (core/grid/lazy_leaves.h): a view of a closed surface
        // reaches about a third of them.
        std::optional<std::vector<DirectGrid>> grids;
        if (vdbEncoding == Encoding::Float) grids = readVdbDirect(a.input, true, true);
        if (!grids) grids = readVdbWithOpenVdb(a.input, vdbEncoding, take, convertSeconds);
        for (auto& g : *grids) {
            note(g.name, g.valueType, g.gridClass);
            if (g.nano && take(g)) add(std::move(*g.nano), g.name, g.lazy, g.reference); // (take() holds for what OpenVDB's path converted)
        }
    } else {
        for (auto& h : readNvdb(a.input)) {
            const auto* m = h.gridMetaData();
            const std::string name = m->shortGridName();
            note(name, nanovdb::toStr(m->gridType()), nanovdb::toStr(m->gridClass()));
            const bool floaty = m->gridType() == nanovdb::GridType::Float || m->gridType() == nanovdb::GridType::Fp16 ||
                                m->gridType() == nanovdb::GridType::Fp8;
            if (!floaty || !wanted(name, m->gridClass() == nanovdb::GridClass::LevelSet)) continue; // (readNvdb refused NaN/Inf)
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

RenderRequest parseRequest(const RenderArgs& a) {
    RenderRequest q;
    q.aov = parseAov(a.aov);
    if (!a.res.empty()) q.res = parseRes(a.res);
    if (!a.projection.empty() && a.projection != "perspective" && a.projection != "orthographic")
        throw UserError("--projection \"" + a.projection + "\" is unknown; valid: perspective, orthographic");
    if (a.depth != "ray" && a.depth != "planar") throw UserError("--depth \"" + a.depth + "\" is unknown; valid: ray, planar");
    if (!a.debugPixel.empty()) {
        const auto p = split(a.debugPixel, ',');
        if (p.size() != 2) throw UserError("--debug-pixel \"" + a.debugPixel + "\" needs X,Y (pixel column and row)");
        q.debugPixel = std::make_pair(int(number(p[0], "--debug-pixel")), int(number(p[1], "--debug-pixel")));
    }
    return q;
}

Camera frameCamera(const RenderArgs& a, const Scene& scene, const RenderRequest& q, const std::vector<RenderObject>& objects,
                   int frame, const FrameRange& range) {
    CameraSpec cam = scene.camera ? cameraAtFrame(*scene.camera, range, frame) : CameraSpec{};
    if (!a.eye.empty()) cam.eye = parseVec(a.eye, "--eye");
    if (!a.lookAt.empty()) cam.lookAt = parseVec(a.lookAt, "--look-at");
    if (!a.up.empty()) cam.up = parseVec(a.up, "--up");
    if (a.fov) cam.fovDeg = *a.fov;
    if (!a.projection.empty()) cam.orthographic = a.projection == "orthographic";
    if (a.orthoWidth) cam.width = *a.orthoWidth;
    int width = scene.image.width, height = scene.image.height;
    if (q.res) std::tie(width, height) = *q.res;
    try {
        return makeCamera(cam, width, height, sceneBounds(objects));
    } catch (const UserError& e) { // the camera comes from the input and the flags: name both
        throw UserError(a.input.string() + (scene.frames ? " frame " + std::to_string(frame) : std::string()) +
                        ": the camera (the scene's and the command line's flags): " + e.what());
    }
}

RenderSettings renderSettings(const RenderArgs& a, const Scene& scene, const RenderRequest& q) {
    RenderSettings rs;
    rs.samples = a.samples ? *a.samples : scene.image.samples;
    rs.background = scene.image.background;
    for (const auto& l : scene.lights) {
        const double len = l.direction.length();
        if (!(len > 0.0)) throw UserError(a.input.string() + ": a light has a zero direction");
        rs.lights.push_back(Light{l.direction / len, l.color});
    }
    rs.aov = q.aov;
    rs.irregularFallback = !a.noIrregularFallback;
    return rs;
}

namespace {

const char* const kRgbaNames[4] = {"R", "G", "B", "A"};

/// With half RGBA alone, each band of tiles goes to the EXR's ZIP compressor as
/// soon as it is done (on the worker that finished it, while its lines are in
/// cache) and no whole-image buffer is kept; the file is the same. Returns the
/// compressed chunks the bands fill, or null when the image is kept whole.
std::unique_ptr<ExrZipChunks> bandSink(RenderSettings& rs, int width, int height) {
    static_assert(kRenderBandLines == kExrZipLines, "a band of tiles is one EXR ZIP chunk");
    const AovFlags& aov = rs.aov;
    if (!rs.halfRgba || aov.depth || aov.normal || aov.error || aov.irregular) return nullptr;
    auto chunks = std::make_unique<ExrZipChunks>(width, height);
    rs.halfBands = [c = chunks.get(), width](int y0, int lines, const uint16_t* bits) {
        ExrImage band;
        band.width = width;
        band.height = lines;
        for (int k = 0; k < 4; ++k) band.channels.push_back({kRgbaNames[k], nullptr, 4, true, bits + k});
        c->add(y0 / kExrZipLines, band, y0);
    };
    return chunks;
}

std::string cameraText(const Camera& camera) {
    std::ostringstream t;
    t << (camera.orthographic ? "orthographic" : "perspective") << " eye=" << fmt(camera.eye) << " look_at=" << fmt(camera.lookAt)
      << " up=" << fmt(camera.up)
      << (camera.orthographic ? " width=" + std::to_string(camera.orthoWidth) : " fov=" + std::to_string(camera.fovDeg));
    return t.str();
}

/// The Z channel's value where no surface was hit: far, finite (compositors and
/// Blender treat 1e10 as the background depth), never 0 (which reads as "at the eye").
constexpr float kDepthMiss = 1e10f;

/// The standard worldToCamera (camera space: x right, y up, z the viewing direction,
/// origin at the eye) and worldToNDC (the image plane, (0, 0) the top-left and (1, 1)
/// the bottom-right corner of the image) attributes, Imath's row-vector layout.
void cameraMatrices(const Camera& c, ExrImage& ex) {
    std::array<float, 16> w2c{};
    for (int i = 0; i < 3; ++i) {
        w2c[4 * i + 0] = float(c.right[i]);
        w2c[4 * i + 1] = float(c.up[i]);
        w2c[4 * i + 2] = float(c.forward[i]);
    }
    w2c[12] = float(-c.eye.dot(c.right));
    w2c[13] = float(-c.eye.dot(c.up));
    w2c[14] = float(-c.eye.dot(c.forward));
    w2c[15] = 1.0f;
    ex.matrices["worldToCamera"] = w2c;
    // Camera to NDC: perspective x_ndc = 0.5 + 0.5 x / (z tan(fov/2)), y_ndc = 0.5 -
    // 0.5 y / (z tan(fov/2) h / w), w = z; orthographic the same with z = 1 and the
    // half-width in place of z tan(fov/2).
    const double aspect = double(c.height) / double(c.width);
    const double halfW = c.orthographic ? 0.5 * c.orthoWidth : c.tanHalfFov(), halfH = halfW * aspect;
    double p[16] = {0.5 / halfW, 0, 0, 0, 0, -0.5 / halfH, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    if (c.orthographic) p[12] = 0.5, p[13] = 0.5;
    else p[8] = 0.5, p[9] = 0.5, p[11] = 1, p[15] = 0;
    std::array<float, 16> w2n{};
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            double v = 0;
            for (int k = 0; k < 4; ++k) v += double(w2c[4 * i + k]) * p[4 * k + j];
            w2n[4 * i + j] = float(v);
        }
    ex.matrices["worldToNDC"] = w2n;
}

/// The EXR (RGBA, AOVs, attributes) and the PNG preview.
void writeImages(const RenderArgs& a, const RenderResult& rr, const RenderSettings& rs, const Camera& camera,
                 const ExrZipChunks* chunks, int threads) {
    const RenderImage& img = rr.image;
    const AovFlags& aov = rs.aov;
    ExrImage ex;
    ex.width = img.width;
    ex.height = img.height;
    const bool half = !a.floatOut;
    for (int c = 0; c < 4; ++c) {
        if (rs.halfRgba) ex.channels.push_back({kRgbaNames[c], nullptr, 4, true, chunks ? nullptr : img.rgbaHalf.data() + c});
        else ex.channels.push_back({kRgbaNames[c], img.rgba.data() + c, 4, half});
    }
    ImageBuffer z;
    if (aov.depth) { // misses far, not at 0; planar: along the view axis (the centre ray of each pixel)
        z.resize(img.depth.size());
        const double tanHalf = camera.tanHalfFov();
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x) {
                const size_t p = size_t(y) * img.width + x;
                const float t = img.depth[p];
                z[p] = t == 0.0f ? kDepthMiss
                       : a.depth == "planar" ? float(t * camera.ray(x + 0.5, y + 0.5, tanHalf).dir.dot(camera.forward))
                                             : t;
            }
        ex.channels.push_back({"Z", z.data(), 1, false});
    }
    if (aov.normal) {
        ex.channels.push_back({"N.X", img.normal.data() + 0, 3, false});
        ex.channels.push_back({"N.Y", img.normal.data() + 1, 3, false});
        ex.channels.push_back({"N.Z", img.normal.data() + 2, 3, false});
    }
    // layer.channel names: compositors (Blender, Nuke, OpenImageIO) read them as layers.
    // One-letter last tokens: Blender's multilayer reader drops "dmap.error" (tests/blender_test.sh).
    if (aov.error) ex.channels.push_back({"dmap_error.V", img.error.data(), 1, false});
    if (aov.irregular) ex.channels.push_back({"dmap_irregular.V", img.irregular.data(), 1, true});
    ex.strings["software"] = std::string("dmap ") + DMAP_VERSION;
    ex.strings["dmapVersion"] = DMAP_VERSION;
    ex.strings["dmapInput"] = a.input.filename().string();
    ex.strings["dmapCamera"] = cameraText(camera);
    ex.floats["renderTime"] = float(rr.stats.seconds);
    ex.floats["dmapFovDeg"] = float(camera.fovDeg);
    ex.ints["samples"] = rs.samples;
    ex.strings["dmapDepth"] = aov.depth ? a.depth + " distance, world units; misses 1e10" : "none";
    cameraMatrices(camera, ex);
    writeExr(a.output, ex, threads, chunks);
    if (!a.png.empty()) {
        const auto px = toSrgb8(img.rgba.data(), img.width, img.height);
        writePng(a.png, px.data(), img.width, img.height);
    }
}

/// Per object its hits and errors; with lazily decoded leaves how many the rays reached.
json objectsJson(const RenderResult& rr, const std::vector<RenderObject>& objects) {
    json objs = json::array();
    for (size_t k = 0; k < rr.stats.objects.size(); ++k) {
        objs.push_back(errorJson(rr.stats.objects[k]));
        if (const auto& lazy = objects[k].lazyLeaves)
            objs.back()["leaves"] = {{"total", lazy->count()}, {"decoded", lazy->decodedCount()}};
    }
    return objs;
}

/// What this render built and what it left out, and why: every optional piece
/// of work a scene may or may not ask for, counted.
json workJson(const FrameResult& f, const std::vector<RenderObject>& objects) {
    json built = json::object(), skipped = json::object();
    const AovFlags& aov = f.rs.aov;
    json aovs = json::array();
    for (const auto& [on, name] : {std::pair{aov.depth, "depth"}, {aov.normal, "normal"}, {aov.error, "error"}, {aov.irregular, "irregular"}})
        if (on) aovs.push_back(name);
    if (aovs.empty()) skipped["aovs"] = "no --aov asked: no AOV buffer allocated or written";
    else built["aovs"] = aovs;
    json fields = json::object(), references = json::array();
    long long decoded = 0, total = 0, lazyObjects = 0;
    for (const RenderObject& o : objects) {
        if (o.normalField) {
            const auto& d = o.normalField->dims();
            fields[o.name] = {{"estimator", o.normals.kind == NormalsSpec::Kind::Binary ? "binary" : "gaussian" + std::to_string(o.normals.gaussianSize)},
                              {"voxels", (long long)d[0] * d[1] * d[2]}};
        }
        if (o.exact) references.push_back(o.name);
        if (o.lazyLeaves) {
            ++lazyObjects;
            decoded += (long long)o.lazyLeaves->decodedCount();
            total += (long long)o.lazyLeaves->count();
        }
    }
    if (fields.empty()) skipped["normal_fields"] = "every object uses distance normals: no binary or Gaussian field built";
    else built["normal_fields"] = fields;
    if (references.empty()) skipped["error_reference"] = "no object has an analytic reference: normal and hit errors not measured";
    else built["error_reference"] = references;
    if (lazyObjects) {
        built["leaves_decoded"] = decoded;
        if (decoded < total) skipped["leaves"] = std::to_string(total - decoded) + " of " + std::to_string(total) + " leaves no ray reached stay undecoded";
    }
    const RenderWork& w = f.rr.stats.work;
    if (w.compositingLoop) built["compositing_loop"] = "several objects or a transparent one";
    else skipped["compositing_loop"] = "one opaque object: its rays take the one-object path";
    if (w.generalPixelLoop) built["general_pixel_loop"] = "AOVs, several samples, a normal field or the compositing loop";
    else skipped["general_pixel_loop"] = "one opaque object, 1 sample, distance normals, no AOV: the plain pixel loop";
    built["start_rasters"] = w.startRasters;
    if (w.rgbaImage) built["rgba_image"] = "a whole-image RGBA buffer";
    else skipped["rgba_image"] = "half RGBA only: bands go to the EXR as they finish";
    return {{"built", built}, {"skipped", skipped}};
}

json stagesJson(const Stages& stages) {
    json st = json::object();
    for (const auto& [k, v] : stages) st[k] = v;
    return st;
}

/// --normals: distance, binary, gaussian7, gaussian13 or gaussian19.
NormalsSpec parseNormalsFlag(const std::string& v) {
    NormalsSpec n;
    if (v == "distance") return n;
    if (v == "binary") {
        n.kind = NormalsSpec::Kind::Binary;
        return n;
    }
    for (int size : {7, 13, 19})
        if (v == "gaussian" + std::to_string(size)) {
            n.kind = NormalsSpec::Kind::Gaussian;
            n.gaussianSize = size;
            return n;
        }
    throw UserError("--normals \"" + v + "\" is unknown; valid: distance, binary, gaussian7, gaussian13, gaussian19");
}

} // namespace

/// Places every moving object where it is at `frame`.
void moveObjects(PreparedInput& in, int frame) {
    for (size_t k = 0; k < in.objects.size(); ++k) {
        if (in.source[k] == size_t(-1)) continue;
        const ObjectMotion& m = in.scene.objects[in.source[k]].motion;
        if (!m.keys.empty()) setMotion(in.objects[k], motionAtFrame(m, frame, in.restCenter[k]));
    }
}

PreparedInput prepareInput(const RenderArgs& a, Scene scene) {
    const auto t0 = Clock::now();
    PreparedInput in;
    if (inputKind(a.input) == InputKind::Grid) {
        std::error_code ec;
        if (!std::filesystem::is_regular_file(a.input, ec)) throw UserError(a.input.string() + ": no such file");
        in.objects = loadGridFile(a, SceneObject{}, in.stages);
        in.source.assign(in.objects.size(), size_t(-1));
    } else {
        in.scene = std::move(scene);
        if (!a.normals.empty())
            for (SceneObject& o : in.scene.objects) o.normals = parseNormalsFlag(a.normals);
        in.objects = buildRenderObjects(a, in.scene, in.warnings, in.stages, in.source);
    }
    for (const RenderObject& o : in.objects) {
        // The distance normal's 6-point stencil reaches 1 voxel either side of a hit and
        // interpolates voxels up to 2 from the surface: a narrower band clamps them.
        const double hw = nanoBackground(o.handle) / o.voxelSize;
        if (o.normals.kind == NormalsSpec::Kind::Distance && hw < kNormalStencilHalfWidth) {
            std::ostringstream w;
            w << o.name << ": the band's half-width of " << hw << " voxels is below the " << kNormalStencilHalfWidth
              << " the distance normal's stencil reads, so normals degrade (a sphere at half-width 1: 1.9 degrees mean error, "
                 "at 2: 0.006); convert with --half-width 2 or more";
            in.warnings.push_back(w.str());
            if (!a.quiet) warn(w.str());
        }
        const auto& wb = o.handle.gridMetaData()->worldBBox();
        in.restCenter.push_back(Vec3d(0.5 * (wb.min()[0] + wb.max()[0]), 0.5 * (wb.min()[1] + wb.max()[1]),
                                      0.5 * (wb.min()[2] + wb.max()[2])));
    }
    in.seconds = since(t0);
    return in;
}

FrameResult renderFrame(const RenderArgs& a, PreparedInput& in, const RenderRequest& q, int frame,
                        const FrameRange& range, RenderCache& cache, std::function<void(double)> progress) {
    const auto t0 = Clock::now();
    FrameResult f;
    moveObjects(in, frame);
    f.camera = frameCamera(a, in.scene, q, in.objects, frame, range);
    f.rs = renderSettings(a, in.scene, q);
    f.rs.halfRgba = !a.floatOut && a.png.empty(); // the EXR's half RGBA is all that is kept
    const std::unique_ptr<ExrZipChunks> chunks = bandSink(f.rs, f.camera.width, f.camera.height);
    f.rs.progress = std::move(progress);
    f.rr = render(in.objects, f.camera, f.rs, &cache);
    f.stages.emplace_back("render", f.rr.stats.seconds);

    const auto tw = Clock::now();
    f.threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
    writeImages(a, f.rr, f.rs, f.camera, chunks.get(), f.threads);
    f.stages.emplace_back("write", since(tw));
    f.seconds = since(t0);
    return f;
}

json renderReport(const RenderArgs& a, const FrameResult& f, const PreparedInput& in, double seconds) {
    const RenderResult& rr = f.rr;
    json report;
    report["command"] = "render";
    report["input"] = a.input.string();
    report["output"] = a.output.string();
    report["dmap_version"] = DMAP_VERSION;
    report["threads"] = f.threads;
    report["seconds"] = seconds;
    report["render_seconds"] = rr.stats.seconds;
    report["width"] = rr.image.width;
    report["height"] = rr.image.height;
    report["samples"] = f.rs.samples;
    report["rays"] = rr.stats.rays;
    report["rays_per_second"] = rr.stats.seconds > 0 ? double(rr.stats.rays) / rr.stats.seconds : 0.0;
    report["camera"] = cameraText(f.camera);
    report["objects"] = objectsJson(rr, in.objects);
    report["work"] = workJson(f, in.objects);
    Stages stages = in.stages;
    stages.insert(stages.end(), f.stages.begin(), f.stages.end());
    report["stages"] = stagesJson(stages);
    report["warnings"] = in.warnings;
    return report;
}

json frameReport(const RenderArgs& a, const FrameResult& f, const PreparedInput& in, int frame) {
    const RenderResult& rr = f.rr;
    json j;
    j["input"] = a.input.string();
    j["frame"] = frame;
    j["output"] = a.output.string();
    if (!a.png.empty()) j["png"] = a.png.string();
    j["seconds"] = f.seconds;
    j["stages"] = stagesJson(f.stages);
    j["rays"] = rr.stats.rays;
    j["rays_per_second"] = rr.stats.seconds > 0 ? double(rr.stats.rays) / rr.stats.seconds : 0.0;
    j["camera"] = cameraText(f.camera);
    j["objects"] = objectsJson(rr, in.objects);
    j["work"] = workJson(f, in.objects);
    return j;
}

void printSummary(const RenderArgs& a, const FrameResult& f, double seconds) {
    const RenderStats& s = f.rr.stats;
    std::cerr << "dmap render: " << a.output.string() << " " << f.rr.image.width << "x" << f.rr.image.height << ", "
              << f.rs.samples << " sample(s), " << s.rays << " rays in " << s.seconds << " s ("
              << (s.seconds > 0 ? s.rays / s.seconds / 1e6 : 0.0) << " Mrays/s), total " << seconds << " s\n";
    for (const auto& o : s.objects) {
        std::cerr << "  " << o.name << ": " << o.hits << " hits";
        if (o.analytic && o.hits)
            std::cerr << ", normal error mean " << o.normalErrorDeg.mean << " deg (p95 " << o.normalErrorDeg.p95 << ", max "
                      << o.normalErrorDeg.max << "), hit error mean " << o.hitErrorMeanVoxels << " vox (max "
                      << o.hitErrorMaxVoxels << ")";
        std::cerr << ", irregular " << (o.hits ? double(o.irregular) / o.hits : 0.0) << "\n";
    }
}

} // namespace dmap::cli
