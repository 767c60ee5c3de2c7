// Masks end to end: NIfTI (AAL atlas, nibabel's anisotropic test image), NRRD (attached,
// gzip, detached), raw; labels; stiff cases; accuracy of cesn against the paper and the
// baselines on voxelized spheres. `dmap_tests -tc="mask accuracy table" --no-skip` prints
// the table of docs/accuracy.md.
#include "core/base/errors.h"
#include "core/mask/mask_baselines.h"
#include "core/mesh/mesh_sdf.h"
#include "core/levelset/nano.h"
#include "core/mask/surface_nets.h"
#include "cli/build.h"
#include "vdbio/mask_io.h"
#include "render/camera.h"
#include "render/renderer.h"

#include <doctest/doctest.h>
#include <openvdb/tools/Interpolation.h>

#include <functional>
#include <zlib.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

using namespace dmap;
namespace fs = std::filesystem;

namespace {

const fs::path kAal = "/usr/share/mricron/templates/aal.nii.gz";
const fs::path kNibabel = "/usr/lib/python3/dist-packages/nibabel/tests/data/standard.nii.gz";

/// True if a system data file a test reads is installed; else the test is skipped
/// with a message naming the file and the Debian package that ships it.
bool installed(const fs::path& file, const char* package) {
    if (fs::exists(file)) return true;
    MESSAGE("skipped: " << file.string() << " is absent (Debian package " << package << ")");
    return false;
}

fs::path scratch(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / "dmap_test_mask";
    fs::create_directories(d);
    return d / name;
}

void writeBytes(const fs::path& p, const std::string& bytes) {
    std::ofstream o(p, std::ios::binary);
    o << bytes;
}

std::string gzipBytes(const std::string& raw) {
    z_stream zs{};
    deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);
    std::string out(deflateBound(&zs, uLong(raw.size())) + 64, '\0');
    zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(raw.data()));
    zs.avail_in = uInt(raw.size());
    zs.next_out = reinterpret_cast<Bytef*>(out.data());
    zs.avail_out = uInt(out.size());
    deflate(&zs, Z_FINISH);
    out.resize(zs.total_out);
    deflateEnd(&zs);
    return out;
}

SceneObject maskObject(const fs::path& p, const std::string& method = "cesn") {
    SceneObject o;
    o.name = "surface";
    MaskSource m;
    m.path = p;
    m.method = method;
    o.source = m;
    return o;
}

/// A raw u8 volume file of dims with inside(i,j,k).
template <typename F>
fs::path rawMask(const std::string& name, std::array<int, 3> d, F inside) {
    std::string bytes(size_t(d[0]) * d[1] * d[2], '\0');
    for (int k = 0; k < d[2]; ++k)
        for (int j = 0; j < d[1]; ++j)
            for (int i = 0; i < d[0]; ++i) bytes[(size_t(k) * d[1] + j) * d[0] + i] = inside(i, j, k) ? 1 : 0;
    const fs::path p = scratch(name + ".raw");
    writeBytes(p, bytes);
    return p;
}

std::vector<BuiltObject> buildRaw(const fs::path& p, std::array<int, 3> d, Vec3d spacing, const std::string& method = "cesn",
                                  int iterations = -1) {
    SceneObject o = maskObject(p, method);
    auto& m = std::get<MaskSource>(o.source);
    m.rawDims = d;
    m.rawSpacing = spacing;
    m.iterations = iterations;
    return buildObject(o, BuildOptions{});
}

double signAgreementOf(const BuiltObject& b) { return b.extra.at("mask").at("sign_agreement").get<double>(); }

} // namespace

TEST_CASE("mask io: the AAL atlas (NIfTI-1 gzip, sform) reads with its dimensions, frame and 116 labels") {
    if (!installed(kAal, "mricron-data")) return;
    MaskSource s;
    s.path = kAal;
    const MaskVolume v = readMaskVolume(s);
    CHECK(v.dims == std::array<int, 3>{181, 217, 181});
    CHECK(v.integerValued);
    // 1 mm voxels, x mirrored (RAS with the index running right to left)
    CHECK(std::abs(std::abs(v.axes(0, 0)) - 1.0) < 1e-6);
    CHECK(std::abs(v.axes(1, 1) - 1.0) < 1e-6);
    CHECK(std::abs(v.axes(2, 2) - 1.0) < 1e-6);
    float maxLabel = 0;
    for (float x : v.values) maxLabel = std::max(maxLabel, x);
    CHECK(maxLabel == 116.0f);
}

TEST_CASE("mask io: an absent label is an error that lists the labels present") {
    if (!installed(kAal, "mricron-data")) return;
    SceneObject o = maskObject(kAal);
    std::get<MaskSource>(o.source).labels = {117};
    CHECK_THROWS_WITH_AS(buildObject(o, BuildOptions{}), doctest::Contains("labels present: 1-116"), UserError);
}

TEST_CASE("mask io: nibabel's anisotropic standard.nii.gz converts with the right spacing and sign") {
    if (!installed(kNibabel, "python3-nibabel")) return;
    MaskSource s;
    s.path = kNibabel;
    const MaskVolume v = readMaskVolume(s);
    CHECK(v.dims == std::array<int, 3>{4, 5, 7});
    // its sform: 1 x 3 x 2 mm voxels (nibabel's test data; nibabel reads the same zooms)
    CHECK(std::abs(Vec3d(v.axes(0, 0), v.axes(1, 0), v.axes(2, 0)).length() - 1.0) < 1e-5);
    CHECK(std::abs(Vec3d(v.axes(0, 1), v.axes(1, 1), v.axes(2, 1)).length() - 3.0) < 1e-5);
    CHECK(std::abs(Vec3d(v.axes(0, 2), v.axes(1, 2), v.axes(2, 2)).length() - 2.0) < 1e-5);
    SceneObject o = maskObject(kNibabel);
    std::get<MaskSource>(o.source).threshold = 1.0;
    const auto built = buildObject(o, BuildOptions{});
    REQUIRE(built.size() == 1);
    CHECK(built[0].voxelSize == doctest::Approx(1.0));
    CHECK(signAgreementOf(built[0]) >= 0.999);
}

TEST_CASE("mask io: NRRD attached raw, attached gzip and detached .nhdr give the same voxels and frame") {
    const std::array<int, 3> d{6, 5, 4};
    std::string raw(size_t(d[0] * d[1] * d[2]) * 2, '\0');
    for (int n = 0; n < d[0] * d[1] * d[2]; ++n) {
        const uint16_t v = uint16_t(n % 7 == 0 ? 3 : 0);
        raw[size_t(2 * n)] = char(v >> 8); // big endian
        raw[size_t(2 * n + 1)] = char(v & 0xff);
    }
    const std::string header = "NRRD0004\n# test\ntype: unsigned short\ndimension: 3\nsizes: 6 5 4\nendian: big\n"
                               "space: left-posterior-superior\nspace directions: (0.5,0,0) (0,0.5,0) (0,0,2.5)\n"
                               "space origin: (10,20,30)\n";
    writeBytes(scratch("a.nrrd"), header + "encoding: raw\n\n" + raw);
    writeBytes(scratch("b.nrrd"), header + "encoding: gzip\n\n" + gzipBytes(raw));
    writeBytes(scratch("c.raw"), raw);
    writeBytes(scratch("c.nhdr"), header + "encoding: raw\ndata file: c.raw\n\n");
    for (const char* name : {"a.nrrd", "b.nrrd", "c.nhdr"}) {
        MaskSource s;
        s.path = scratch(name);
        const MaskVolume v = readMaskVolume(s);
        INFO(name);
        CHECK(v.dims == d);
        // LPS turned RAS (NIfTI's world): x and y negated, directions and origin.
        CHECK(v.axes(0, 0) == -0.5);
        CHECK(v.axes(1, 1) == -0.5);
        CHECK(v.axes(2, 2) == 2.5);
        CHECK(v.origin == Vec3d(-10, -20, 30));
        CHECK(v.format.find("LPS turned RAS") != std::string::npos);
        int threes = 0;
        for (size_t n = 0; n < v.values.size(); ++n) {
            CHECK(v.values[n] == (n % 7 == 0 ? 3.0f : 0.0f));
            threes += v.values[n] == 3.0f;
        }
        CHECK(threes == 18);
    }
    // The same voxels written in RAS land where the LPS file's do; a space dmap cannot
    // map is refused with the valid ones.
    writeBytes(scratch("ras.nrrd"), "NRRD0004\ntype: unsigned short\ndimension: 3\nsizes: 6 5 4\nendian: big\n"
                                    "space: RAS\nspace directions: (-0.5,0,0) (0,-0.5,0) (0,0,2.5)\n"
                                    "space origin: (-10,-20,30)\nencoding: raw\n\n" + raw);
    MaskSource ras, lps;
    ras.path = scratch("ras.nrrd");
    lps.path = scratch("a.nrrd");
    const MaskVolume vr = readMaskVolume(ras), vl = readMaskVolume(lps);
    CHECK(vr.axes == vl.axes);
    CHECK(vr.origin == vl.origin);
    writeBytes(scratch("odd.nrrd"), "NRRD0004\ntype: unsigned short\ndimension: 3\nsizes: 6 5 4\nendian: big\n"
                                    "space: right-anterior-superior-time\nencoding: raw\n\n" + raw);
    MaskSource odd;
    odd.path = scratch("odd.nrrd");
    CHECK_THROWS_WITH_AS(readMaskVolume(odd), doctest::Contains("left-posterior-superior (LPS)"), UserError);
    // truncated data and absurd sizes are refused before allocating
    writeBytes(scratch("t.nrrd"), header + "encoding: raw\n\n" + raw.substr(0, 50));
    MaskSource t;
    t.path = scratch("t.nrrd");
    CHECK_THROWS_WITH_AS(readMaskVolume(t), doctest::Contains("truncated"), UserError);
    writeBytes(scratch("huge.nrrd"), "NRRD0004\ntype: float\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\n\n");
    t.path = scratch("huge.nrrd");
    CHECK_THROWS_WITH_AS(readMaskVolume(t), doctest::Contains("memory"), ResourceError);
}

TEST_CASE("mask io: raw needs dims and the exact size") {
    const fs::path p = rawMask("r", {4, 4, 4}, [](int, int, int) { return true; });
    SceneObject o = maskObject(p);
    CHECK_THROWS_WITH_AS(buildObject(o, BuildOptions{}), doctest::Contains("--dims"), UserError);
    CHECK_THROWS_WITH_AS(buildRaw(p, {4, 4, 5}, Vec3d(1.0)), doctest::Contains("needs exactly 80"), UserError);
}

TEST_CASE("masks: stiff cases") {
    SUBCASE("single voxel") {
        const auto b = buildRaw(rawMask("one", {1, 1, 1}, [](int, int, int) { return true; }), {1, 1, 1}, Vec3d(1.0));
        REQUIRE(b.size() == 1);
        CHECK(b[0].grid->activeVoxelCount() > 0);
        CHECK(signAgreementOf(b[0]) == 1.0);
        CHECK(b[0].grid->tree().getValue(openvdb::Coord(0, 0, 0)) < 0);
    }
    SUBCASE("full mask touching every border") {
        const auto b = buildRaw(rawMask("full", {6, 7, 8}, [](int, int, int) { return true; }), {6, 7, 8}, Vec3d(1.0));
        CHECK(signAgreementOf(b[0]) >= 0.999);
        CHECK(b[0].grid->tree().getValue(openvdb::Coord(3, 3, 4)) < 0);
        CHECK(b[0].grid->tree().getValue(openvdb::Coord(-2, 3, 4)) > 0);
    }
    SUBCASE("empty mask") {
        CHECK_THROWS_WITH_AS(buildRaw(rawMask("empty", {5, 5, 5}, [](int, int, int) { return false; }), {5, 5, 5}, Vec3d(1.0)),
                             doctest::Contains("the mask is empty"), UserError);
    }
    SUBCASE("checkerboard") {
        const auto b = buildRaw(rawMask("checker", {6, 6, 6}, [](int i, int j, int k) { return (i + j + k) % 2 == 0; }),
                                {6, 6, 6}, Vec3d(1.0));
        CHECK(b[0].extra["mask"]["ambiguous_cubes"].get<uint64_t>() > 0);
        CHECK(signAgreementOf(b[0]) >= 0.999);
    }
    SUBCASE("anisotropy 1:10") {
        const auto b = buildRaw(rawMask("aniso", {24, 24, 5},
                                        [](int i, int j, int k) {
                                            const double x = i - 11.5, y = j - 11.5, z = (k - 2) * 10.0;
                                            return x * x + y * y + z * z < 100.0;
                                        }),
                                {24, 24, 5}, Vec3d(1.0, 1.0, 10.0));
        CHECK(signAgreementOf(b[0]) >= 0.999);
        CHECK(b[0].voxelSize == 1.0);
    }
    SUBCASE("a 2048 x 2048 x 1 slice") {
        const auto b = buildRaw(rawMask("slice", {2048, 2048, 1},
                                        [](int i, int j, int) {
                                            const double x = i - 1024, y = j - 1024;
                                            return x * x + y * y < 300.0 * 300.0;
                                        }),
                                {2048, 2048, 1}, Vec3d(1.0));
        CHECK(signAgreementOf(b[0]) >= 0.999);
        CHECK(b[0].grid->tree().getValue(openvdb::Coord(1024, 1024, 0)) < 0);
    }
    SUBCASE("iteration budget") {
        const auto b = buildRaw(rawMask("budget", {20, 20, 20},
                                        [](int i, int j, int k) {
                                            const double x = i - 9.6, y = j - 10.1, z = k - 9.8;
                                            return x * x + y * y + z * z < 49.0;
                                        }),
                                {20, 20, 20}, Vec3d(1.0), "cesn", 2);
        REQUIRE(b[0].warnings.size() == 1);
        CHECK(b[0].warnings[0].find("iteration budget of 2") != std::string::npos);
        CHECK(b[0].extra["mask"]["iterations"].get<int>() == 2);
        CHECK_FALSE(b[0].extra["mask"]["converged"].get<bool>());
    }
}

namespace {

struct Measured {
    SurfaceError err;    ///< world units
    openvdb::FloatGrid::Ptr grid;
    double seconds = 0;  ///< net + relax + triangulate + distance (or edt + sampling)
    bool empty = false;
};

/// The core pipeline of build_mask.cpp on a voxelized analytic shape, measured at the zero
/// crossings of the distance grid against the exact surface.
Measured measure(const AnalyticSdf& shape, const Vec3d& spacing, const std::string& method) {
    if (method == "auto") return measure(shape, spacing, chooseMaskMethod(voxelizeShape(shape, spacing, 5)).method);
    const auto t0 = std::chrono::steady_clock::now();
    const BinaryMask mask = voxelizeShape(shape, spacing, 5);
    const double vs = std::min(spacing[0], std::min(spacing[1], spacing[2]));
    const ExactDistance exact = [&](const Vec3d& p) { return shape.distance(p); };
    Measured m;
    openvdb::FloatGrid::Ptr grid;
    if (method == "edt") {
        grid = sampleLatticeBand(mask, MaskFrame{}, signedEdt(mask), 1e30f, vs, 3.0);
    } else {
        BinaryMask netMask = mask;
        std::vector<float> field;
        if (method == "gaussian") {
            field = gaussianSmooth(mask, 1.0);
            for (size_t i = 0; i < field.size(); ++i) netMask.inside[i] = field[i] >= 0.5f;
            if (netMask.countInside() == 0) {
                m.empty = true;
                return m;
            }
        } else if (method == "crossings") {
            field.assign(mask.inside.begin(), mask.inside.end());
        }
        SurfaceNet net = buildSurfaceNet(netMask);
        if (!field.empty()) placeNodesAtCrossings(net, netMask, field, 0.5f, 0.0f);
        const NetMethod nm = method == "cesn" ? NetMethod::Cesn : method == "cesn-paper" ? NetMethod::Paper : NetMethod::Naive;
        relaxNet(net, netMask, {nm, -1, true});
        MeshBandOptions mo;
        mo.voxelSize = vs;
        mo.sign = SignMethod::Flood;
        grid = meshToNarrowBand(triangulateNet(net, netMask), mo).grid;
    }
    m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    m.err = surfaceError(*grid, exact);
    m.grid = grid;
    return m;
}

/// Mean angle (degrees) between the renderer's shaded normal (the paper's central
/// differences of the distance map) and the exact normal of the analytic shape at each
/// first hit: 256 x 256 pixels, default camera framing the grid, from the render report.
double renderedNormalError(const openvdb::FloatGrid& grid, const AnalyticSdf& shape, double voxelSize) {
    RenderObject o;
    o.name = "mask";
    o.handle = toNano(grid, Encoding::Float, NanoUse::Render);
    o.voxelSize = voxelSize;
    o.exact = shape;
    std::vector<RenderObject> objects;
    objects.push_back(std::move(o));
    const Camera cam = makeCamera(CameraSpec{}, 256, 256, sceneBounds(objects));
    RenderSettings rs;
    const RenderResult r = render(objects, cam, rs);
    return r.stats.objects.at(0).normalErrorDeg.mean;
}

} // namespace

TEST_CASE("masks: cesn beats the paper's relaxation and the baselines on voxelized spheres") {
    const AnalyticSdf r10(Sphere{Vec3d(0.31, 0.17, -0.23), 10.0});
    const Measured cesn = measure(r10, Vec3d(1.0), "cesn");
    CHECK(cesn.err.meanAbs <= 0.10);
    // the shaded normals too: relaxed nets give smoother distance gradients than the terraces
    // of the cube-centre net
    const double cesnNormal = renderedNormalError(*cesn.grid, r10, 1.0);
    const double naiveNormal = renderedNormalError(*measure(r10, Vec3d(1.0), "naive").grid, r10, 1.0);
    INFO("rendered normal error: cesn " << cesnNormal << " deg, naive " << naiveNormal << " deg");
    CHECK(cesnNormal > 0.0);
    CHECK(cesnNormal < 0.5 * naiveNormal);
    for (const char* peer : {"naive", "cesn-paper", "crossings", "edt"}) {
        INFO(peer);
        CHECK(cesn.err.meanAbs < measure(r10, Vec3d(1.0), peer).err.meanAbs);
    }
    const AnalyticSdf r3(Sphere{Vec3d(0.31, 0.17, -0.23), 3.0});
    const Measured small = measure(r3, Vec3d(1.0), "cesn");
    const Measured gauss = measure(r3, Vec3d(1.0), "gaussian");
    CHECK(small.err.meanAbs < gauss.err.meanAbs);
}

TEST_CASE("mask accuracy table" * doctest::skip()) {
    struct Shape {
        std::string name;
        ShapeParams p;
    };
    const std::vector<Shape> shapes = {
        {"sphere r30", Sphere{Vec3d(0.31, 0.17, -0.23), 30.0}},
        {"sphere r10", Sphere{Vec3d(0.31, 0.17, -0.23), 10.0}},
        {"sphere r3", Sphere{Vec3d(0.31, 0.17, -0.23), 3.0}},
        {"sphere r1.5", Sphere{Vec3d(0.31, 0.17, -0.23), 1.5}},
        {"torus 12/4", Torus{Vec3d(0.2, 0.1, 0.3), 12.0, 4.0, Vec3d(0.3, 1.0, 0.2)}},
        {"cube 16 off-axis", Box{Vec3d(0.2, 0.1, 0.3), Vec3d(16.0), Vec3d(20.0, 30.0, 10.0)}},
    };
    const std::vector<std::pair<std::string, Vec3d>> spacings = {
        {"1:1:1", Vec3d(1.0)}, {"0.25:0.25:1.4", Vec3d(0.25, 0.25, 1.4)}, {"1:1:5", Vec3d(1.0, 1.0, 5.0)}};
    std::printf("| shape | spacing | method | mean (vox) | max (vox) | mean (mm) | max (mm) | normal (deg) | seconds |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|\n");
    for (const auto& [sp, s] : spacings)
        for (const Shape& sh : shapes) {
            // shapes are in voxels of the finest axis: scale to world units
            const double unit = std::min(s[0], std::min(s[1], s[2]));
            ShapeParams p = sh.p;
            if (auto* q = std::get_if<Sphere>(&p)) { q->radius *= unit; q->center *= unit; }
            if (auto* q = std::get_if<Torus>(&p)) { q->majorRadius *= unit; q->minorRadius *= unit; q->center *= unit; }
            if (auto* q = std::get_if<Box>(&p)) { q->size *= unit; q->center *= unit; }
            const AnalyticSdf shape(p);
            for (const char* method : {"naive", "crossings", "cesn-paper", "gaussian", "edt", "cesn"}) {
                const Measured m = measure(shape, s, method);
                if (m.empty) {
                    std::printf("| %s | %s | %s | erased | | | | | |\n", sh.name.c_str(), sp.c_str(), method);
                    continue;
                }
                const double normalDeg = renderedNormalError(*m.grid, shape, unit);
                std::printf("| %s | %s | %s | %.3f | %.3f | %.4f | %.4f | %.2f | %.3f |\n", sh.name.c_str(), sp.c_str(), method,
                            m.err.meanAbs / unit, m.err.maxAbs / unit, m.err.meanAbs, m.err.maxAbs, normalDeg, m.seconds);
                std::fflush(stdout);
            }
        }
}

TEST_CASE("--method auto picks within 15 % of the best method on every anisotropic sphere and torus") {
    // Spheres of radius 1.5 to 30 (voxels of the finest spacing) and the torus of the
    // accuracy table, at both anisotropies of docs/accuracy.md: the method auto picks
    // has a mean distance error at most 1.15 x the lowest of crossings, edt and cesn.
    // The picks themselves are asserted where the table's winner is clear.
    struct Row {
        ShapeParams p;
        const char* expect; // nullptr: no assertion on the name
    };
    const std::vector<Row> rows = {
        {Sphere{Vec3d(0.31, 0.17, -0.23), 30.0}, "edt"},   {Sphere{Vec3d(0.31, 0.17, -0.23), 20.0}, nullptr},
        {Sphere{Vec3d(0.31, 0.17, -0.23), 14.0}, "cesn"},  {Sphere{Vec3d(0.31, 0.17, -0.23), 10.0}, "cesn"},
        {Sphere{Vec3d(0.31, 0.17, -0.23), 7.0}, nullptr},  {Sphere{Vec3d(0.31, 0.17, -0.23), 5.0}, "cesn"},
        {Sphere{Vec3d(0.31, 0.17, -0.23), 3.0}, "crossings"}, {Sphere{Vec3d(0.31, 0.17, -0.23), 2.0}, "crossings"},
        {Sphere{Vec3d(0.31, 0.17, -0.23), 1.5}, nullptr},  {Torus{Vec3d(0.2, 0.1, 0.3), 12.0, 4.0, Vec3d(0.3, 1.0, 0.2)}, "cesn"},
    };
    for (const Vec3d s : {Vec3d(0.25, 0.25, 1.4), Vec3d(1.0, 1.0, 5.0)})
        for (const Row& row : rows) {
            const double unit = std::min(s[0], std::min(s[1], s[2]));
            ShapeParams p = row.p;
            if (auto* q = std::get_if<Sphere>(&p)) { q->radius *= unit; q->center *= unit; }
            if (auto* q = std::get_if<Torus>(&p)) { q->majorRadius *= unit; q->minorRadius *= unit; q->center *= unit; }
            const AnalyticSdf sh(p);
            const MethodChoice c = chooseMaskMethod(voxelizeShape(sh, s, 5));
            double best = 1e300, picked = 0.0;
            std::string line;
            for (const char* m : {"crossings", "edt", "cesn"}) {
                const double e = measure(sh, s, m).err.meanAbs / unit;
                best = std::min(best, e);
                if (c.method == m) picked = e;
                line += std::string(" ") + m + " " + std::to_string(e);
            }
            INFO(sh.describe() << " at " << s[0] << ":" << s[1] << ":" << s[2] << ": " << c.rule << ";" << line);
            CHECK(picked > 0.0);
            CHECK(picked <= 1.15 * best);
            if (row.expect) CHECK(c.method == row.expect);
        }
    // Isotropic masks: cesn, the lowest error on every isotropic row.
    const MethodChoice iso = chooseMaskMethod(voxelizeShape(AnalyticSdf(Sphere{Vec3d(0.31, 0.17, -0.23), 3.0}), Vec3d(1.0), 5));
    CHECK(iso.method == "cesn");
    CHECK(chooseMaskMethod(voxelizeShape(AnalyticSdf(Sphere{Vec3d(0.0), 3.0}), Vec3d(1.0, 1.0, 1.4), 5)).method == "cesn");
}

TEST_CASE("--method auto through the build: the report names the pick and its rule; crossings is a method") {
    // A ball of radius 6 mm at 1 x 1 x 5 mm (1.2 slices): auto picks cesn; at radius
    // 2.2 mm (0.44 slice) crossings; at 18 mm (3.6 slices) edt; the crossings build's zero crossings lie half-way
    // between inside and outside centres along z (binary 0.5 crossings).
    for (const auto& [radius, expect] : std::vector<std::pair<double, std::string>>{{6.0, "cesn"}, {2.2, "crossings"}, {18.0, "edt"}}) {
        const std::array<int, 3> d{40, 40, 11};
        const fs::path p = rawMask("auto_ball", d, [&](int i, int j, int k) {
            const double x = i - 19.6, y = j - 20.3, z = (k - 5.1) * 5.0;
            return x * x + y * y + z * z < radius * radius;
        });
        const auto built = buildRaw(p, d, Vec3d(1.0, 1.0, 5.0), "auto");
        REQUIRE(built.size() == 1);
        const auto& info = built[0].extra.at("mask");
        INFO(info.value("method_rule", std::string()));
        CHECK(info.at("method_requested") == "auto");
        CHECK(info.at("method") == expect);
        CHECK(info.at("method_rule").get<std::string>().find(": " + expect) != std::string::npos);
        CHECK(info.at("anisotropy").get<double>() == doctest::Approx(5.0));
        CHECK(signAgreementOf(built[0]) == 1.0);
        CHECK(built[0].grid->activeVoxelCount() > 0);
    }
    const fs::path p = rawMask("auto_iso", {12, 12, 12}, [](int i, int j, int k) { return (i - 5.6) * (i - 5.6) + (j - 6.2) * (j - 6.2) + (k - 5.9) * (k - 5.9) < 12.0; });
    const auto iso = buildRaw(p, {12, 12, 12}, Vec3d(1.0), "auto");
    CHECK(iso[0].extra.at("mask").at("method") == "cesn");
    const auto cr = buildRaw(p, {12, 12, 12}, Vec3d(1.0), "crossings");
    CHECK(cr[0].extra.at("mask").at("method") == "crossings");
    CHECK(!cr[0].extra.at("mask").contains("method_requested"));
    // The crossings net's surface: between (5,6,6) inside and (2,6,6) ... sampled at a
    // mixed x edge, the zero lies at the edge midpoint: value 0 at x = 2.5 on row (y 6, z 6).
    const openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> smp(*cr[0].grid);
    CHECK(std::abs(smp.wsSample(openvdb::Vec3d(2.5, 6.0, 6.0))) < 0.05);
    CHECK_THROWS_WITH_AS(buildRaw(p, {12, 12, 12}, Vec3d(1.0), "best"), doctest::Contains("valid: auto, cesn, cesn-paper, naive, crossings"),
                         UserError);
}

TEST_CASE("why cesn loses the anisotropic off-axis cube" * doctest::skip()) {
    // The cube row (docs/accuracy.md): mean distance error of the zero crossings within
    // 1.5 voxels (finest spacing) of an edge and elsewhere, per method.
    for (const Vec3d s : {Vec3d(1.0), Vec3d(0.25, 0.25, 1.4), Vec3d(1.0, 1.0, 5.0)}) {
        const double unit = std::min(s[0], std::min(s[1], s[2]));
        const Box box{Vec3d(0.2, 0.1, 0.3) * unit, Vec3d(16.0 * unit), Vec3d(20.0, 30.0, 10.0)};
        const AnalyticSdf sh(box);
        const Mat3d r = rotationXYZ(box.rotationDeg);
        auto nearEdge = [&](const Vec3d& p) {
            const Vec3d q = r.transpose() * (p - box.center);
            int close = 0;
            for (int a = 0; a < 3; ++a) close += std::abs(std::abs(q[a]) - 0.5 * box.size[a]) < 1.5 * unit;
            return close >= 2;
        };
        for (const char* m : {"crossings", "edt", "cesn"}) {
            const Measured all = measure(sh, s, m);
            for (int edge = 0; edge < 2; ++edge) {
                std::atomic<uint64_t> n{0};
                const ExactDistance part = [&](const Vec3d& p) {
                    if (nearEdge(p) != bool(edge)) return 0.0;
                    ++n;
                    return sh.distance(p);
                };
                const SurfaceError e = surfaceError(*all.grid, part);
                std::printf("cube at %g:%g:%g %s %s: mean %.3f voxels over %llu crossings\n", s[0], s[1], s[2], m,
                            edge ? "near edges" : "faces", e.meanAbs * double(e.samples) / double(std::max<uint64_t>(n, 1)) / unit,
                            (unsigned long long)n.load());
            }
        }
    }
}

TEST_CASE("cesn anisotropic probe" * doctest::skip()) {
    for (const Vec3d s : {Vec3d(1.0), Vec3d(0.25, 0.25, 1.4), Vec3d(1.0, 1.0, 5.0)})
        for (double r : {30.0, 10.0, 3.0}) {
            const double unit = std::min(s[0], std::min(s[1], s[2]));
            const AnalyticSdf sh(Sphere{Vec3d(0.31, 0.17, -0.23) * unit, r * unit});
            const Measured m = measure(sh, s, "cesn");
            std::printf("spacing %g:%g:%g r %g: cesn mean %.3f max %.3f voxels\n", s[0], s[1], s[2], r, m.err.meanAbs / unit,
                        m.err.maxAbs / unit);
        }
}

TEST_CASE("masks are sign-faithful at every boundary centre, at 1:1:1, 0.62:0.62:1.33, 0.96:0.96:1.5 and 1:1:5") {
    // Thresholding the output at 0 gives back the mask: at every voxel centre next to
    // a label change (and the ring just beyond the dims), the output's trilinear value
    // is < 0 exactly where the mask is set. Checked here with OpenVDB's own sampler at
    // the centres' world positions, independently of the report.
    const std::array<int, 3> d{26, 24, 18};
    struct Shape {
        const char* name;
        std::function<bool(int, int, int)> inside;
    };
    const std::vector<Shape> shapes = {
        {"ball", [](int i, int j, int k) { return (i - 12.3) * (i - 12.3) + (j - 11.6) * (j - 11.6) + 2.0 * (k - 8.4) * (k - 8.4) < 40.0; }},
        {"plate", [](int i, int j, int k) { return j > 2 && j < 21 && int(std::floor(k - 0.37 * i)) == 2; }},      // 1 voxel thick, tilted
        {"rod", [](int i, int j, int k) { return i > 1 && i < 24 && j == 5 + (i * 2) / 3 && k == 9; }},          // 1 voxel across
        {"plates", [](int i, int j, int k) { return (i % 4 == 1 && j > 3 && j < 20 && k > 2 && k < 15) || (k == 8 && i < 20); }},
    };
    const std::vector<Vec3d> spacings = {Vec3d(1, 1, 1), Vec3d(0.62, 0.62, 1.33), Vec3d(0.96, 0.96, 1.5), Vec3d(1, 1, 5)};
    for (const Shape& sh : shapes)
        for (const Vec3d& sp : spacings)
            for (const std::string method : {"cesn", "edt"}) {
                const std::string shape = sh.name;
                CAPTURE(shape);
                CAPTURE(sp);
                CAPTURE(method);
                const fs::path p = rawMask(std::string("faithful_") + sh.name, d, sh.inside);
                const auto b = buildRaw(p, d, sp, method);
                REQUIRE(b.size() == 1);
                const auto& info = b[0].extra.at("mask");
                CHECK(info.at("sign_agreement").get<double>() == 1.0);
                CHECK(info.at("sign_repair").at("left_wrong").get<uint64_t>() == 0);
                openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> sampler(*b[0].grid);
                auto set = [&](int i, int j, int k) {
                    return i >= 0 && j >= 0 && k >= 0 && i < d[0] && j < d[1] && k < d[2] && sh.inside(i, j, k);
                };
                uint64_t boundary = 0, wrong = 0;
                for (int k = -1; k <= d[2]; ++k)
                    for (int j = -1; j <= d[1]; ++j)
                        for (int i = -1; i <= d[0]; ++i) {
                            const bool in = set(i, j, k);
                            if (set(i - 1, j, k) == in && set(i + 1, j, k) == in && set(i, j - 1, k) == in &&
                                set(i, j + 1, k) == in && set(i, j, k - 1) == in && set(i, j, k + 1) == in)
                                continue;
                            ++boundary;
                            const double v = sampler.wsSample(openvdb::Vec3d(i * sp[0], j * sp[1], k * sp[2]));
                            wrong += in ? !(v < 0) : !(v >= 0);
                        }
                CHECK(boundary > 50);
                CHECK(wrong == 0);
                CHECK(info.at("boundary_voxels").get<uint64_t>() == boundary);
            }
}
