// Renderer tests: analytic hit points, thin features, extreme rays and cameras,
// encodings, determinism across thread counts, transparency, every pixel finite.
#include "render/renderer.h"

#include "core/base/errors.h"
#include "cli/build.h"

#include <Imath/half.h>
#include <doctest/doctest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>
#include <vector>

using namespace dmap;

namespace {

RenderObject makeObject(const ShapeParams& shape, double voxelSize, Encoding enc = Encoding::Float,
                        NormalsSpec normals = {}, double opacity = 1.0, const std::string& name = "obj") {
    SceneObject so;
    so.name = name;
    std::visit([&](const auto& s) { so.source = s; }, shape);
    so.voxelSize = voxelSize;
    so.encoding = enc;
    so.normals = normals;
    so.material.opacity = opacity;
    BuildOptions opt;
    auto built = buildObject(so, opt);
    REQUIRE(built.size() == 1);
    return prepareObject(built[0], so);
}

Camera lookCamera(Vec3d eye, Vec3d at, int w, int h, double fov = 30.0, bool ortho = false, double orthoWidth = 1.0) {
    CameraSpec cs;
    cs.eye = eye;
    cs.lookAt = at;
    cs.fovDeg = fov;
    cs.orthographic = ortho;
    if (ortho) cs.width = orthoWidth;
    return makeCamera(cs, w, h, BBoxd());
}

bool allFinite(const RenderImage& im) {
    for (const auto* v : {&im.rgba, &im.depth, &im.normal, &im.error, &im.irregular})
        for (float x : *v)
            if (!std::isfinite(x)) return false;
    return true;
}

RenderSettings withAovs() {
    RenderSettings s;
    s.aov.depth = s.aov.normal = s.aov.error = s.aov.irregular = true;
    return s;
}

double centreDepth(const RenderResult& r) {
    const auto& im = r.image;
    return im.depth[size_t(im.height / 2) * im.width + im.width / 2];
}

} // namespace

TEST_CASE("a sphere of radius 5 at x=20 seen from x=2 is hit at t=13") {
    auto obj = makeObject(Sphere{Vec3d(20, 0, 0), 5.0}, 0.25);
    std::vector<RenderObject> objs;
    objs.push_back(std::move(obj));
    // Odd size so the centre pixel's ray is exactly the +x axis.
    const Camera cam = lookCamera(Vec3d(2, 0, 0), Vec3d(20, 0, 0), 33, 33, 20.0);
    const auto r = render(objs, cam, withAovs());
    CHECK(centreDepth(r) == doctest::Approx(13.0).epsilon(1e-4));
    const auto& im = r.image;
    const size_t c = size_t(16) * 33 + 16;
    CHECK(im.normal[3 * c + 0] == doctest::Approx(-1.0).epsilon(1e-3));
    CHECK(im.rgba[4 * c + 3] == 1.0f);
    CHECK(allFinite(im));
    REQUIRE(r.stats.objects.size() == 1);
    const auto& st = r.stats.objects[0];
    CHECK(st.hits > 0);
    CHECK(st.hitErrorMaxVoxels < 0.02);     // trilinear zero vs exact sphere, 20 voxels radius
    CHECK(st.normalErrorDeg.mean < 0.2);
    CHECK(st.normalErrorDeg.max < 1.0);
}

TEST_CASE("the trilinear zero crossing is refined far below 1e-3 voxel") {
    // An axis-aligned plane face of a big box is exactly representable: the
    // trilinear field of exact distances to a plane is the plane's distance.
    auto obj = makeObject(Box{Vec3d(0, 0, 0), Vec3d(40, 40, 40), Vec3d(0)}, 1.0);
    std::vector<RenderObject> objs;
    objs.push_back(std::move(obj));
    const Camera cam = lookCamera(Vec3d(3.3, 2.7, 60), Vec3d(3.3, 2.7, 0), 9, 9, 5.0);
    const auto r = render(objs, cam, withAovs());
    CHECK(std::abs(centreDepth(r) - 40.0) < 1e-4);
    CHECK(r.stats.objects[0].hitErrorMaxVoxels < 1e-3);
}

TEST_CASE("thin features are not stepped over") {
    SUBCASE("a sphere of radius 1.5 voxels") {
        auto obj = makeObject(Sphere{Vec3d(0.3, 0.1, -0.2), 1.5}, 1.0);
        std::vector<RenderObject> objs;
        objs.push_back(std::move(obj));
        // Orthographic, 8 voxels across: pixels whose ray passes within 1 voxel of the
        // centre must hit (the trilinear surface of a 1.5-voxel sphere is within ~0.5 voxel).
        const int n = 64;
        const Camera cam = lookCamera(Vec3d(0.3, 0.1, 30), Vec3d(0.3, 0.1, -0.2), n, n, 30, true, 8.0);
        const auto r = render(objs, cam, withAovs());
        int must = 0, got = 0;
        for (int y = 0; y < n; ++y)
            for (int x = 0; x < n; ++x) {
                const Ray ray = cam.ray(x + 0.5, y + 0.5);
                const Vec3d q = ray.origin - Vec3d(0.3, 0.1, -0.2);
                const double dx = q[0], dy = q[1];
                if (std::sqrt(dx * dx + dy * dy) < 1.0) {
                    ++must;
                    got += r.image.rgba[4 * (size_t(y) * n + x) + 3] > 0.5f;
                }
            }
        CHECK(must > 100);
        CHECK(got == must);
    }
    SUBCASE("a plate 1 voxel thick at a grazing angle") {
        // Plate 1 voxel thick in z, seen at 3 degrees from its plane.
        auto obj = makeObject(Box{Vec3d(0, 0, 0), Vec3d(60, 60, 1.0), Vec3d(0)}, 1.0);
        std::vector<RenderObject> objs;
        objs.push_back(std::move(obj));
        const double a = 3.0 * M_PI / 180.0;
        const Vec3d eye(0, -80 * std::cos(a), 80 * std::sin(a));
        const int w = 64, h = 16;
        const Camera cam = lookCamera(eye, Vec3d(0, 0, 0), w, h, 20.0);
        const auto r = render(objs, cam, withAovs());
        // Every ray whose path through the exact slab |z| <= 0.5 (within |x|,|y| < 25)
        // is longer than 2 voxels must hit.
        int must = 0, got = 0;
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const Ray ray = cam.ray(x + 0.5, y + 0.5);
                if (ray.dir[2] == 0.0) continue;
                const double t0 = (0.5 - ray.origin[2]) / ray.dir[2], t1 = (-0.5 - ray.origin[2]) / ray.dir[2];
                const double ta = std::min(t0, t1), tb = std::max(t0, t1);
                if (tb < 0 || tb - ta < 2.0) continue;
                const Vec3d pa = ray(ta), pb = ray(tb);
                if (std::max({std::abs(pa[0]), std::abs(pa[1]), std::abs(pb[0]), std::abs(pb[1])}) > 25.0) continue;
                ++must;
                got += r.image.rgba[4 * (size_t(y) * w + x) + 3] > 0.5f;
            }
        CHECK(must > 50);
        CHECK(got == must);
        CHECK(allFinite(r.image));
    }
}

TEST_CASE("a camera inside an object sees its inside at the exact distance") {
    auto obj = makeObject(Sphere{Vec3d(1, 2, 3), 10.0}, 0.5);
    std::vector<RenderObject> objs;
    objs.push_back(std::move(obj));
    const Camera cam = lookCamera(Vec3d(1, 2, 3), Vec3d(1, 2, -10), 31, 21, 90.0);
    const auto r = render(objs, cam, withAovs());
    for (size_t i = 0; i < r.image.depth.size(); ++i) {
        REQUIRE(r.image.rgba[4 * i + 3] == 1.0f);
        REQUIRE(std::abs(r.image.depth[i] - 10.0) < 0.01);
    }
    CHECK(allFinite(r.image));
}

TEST_CASE("rays with +0 and -0 direction components") {
    auto obj = makeObject(Box{Vec3d(0, 0, 0), Vec3d(8, 8, 8), Vec3d(0)}, 1.0);
    std::vector<RenderObject> objs;
    objs.push_back(std::move(obj));
    for (double zx : {0.0, -0.0})
        for (double zy : {0.0, -0.0}) {
            Camera c;
            c.orthographic = true;
            c.eye = Vec3d(0.5, 0.5, 30);
            c.forward = Vec3d(zx, zy, -1.0);
            c.right = Vec3d(1.0, -zy, zx);
            c.up = Vec3d(-zx, 1.0, zy);
            c.orthoWidth = 4.0;
            c.width = c.height = 5;
            const auto r = render(objs, c, withAovs());
            // The face z = 4 is hit at t = 26 by every ray, through voxel faces exactly.
            for (size_t i = 0; i < r.image.depth.size(); ++i) CHECK(std::abs(r.image.depth[i] - 26.0) < 1e-4);
            CHECK(allFinite(r.image));
        }
}

TEST_CASE("grazing rays along a face") {
    auto obj = makeObject(Box{Vec3d(0, 0, 0), Vec3d(20, 20, 20), Vec3d(0)}, 1.0);
    std::vector<RenderObject> objs;
    objs.push_back(std::move(obj));
    // Orthographic rays travelling exactly in the plane z = 10 (the top face) and just above/below.
    Camera c;
    c.orthographic = true;
    c.eye = Vec3d(-40, 0, 10);
    c.forward = Vec3d(1, 0, 0);
    c.right = Vec3d(0, -1, 0);
    c.up = Vec3d(0, 0, 1);
    c.orthoWidth = 4.0;
    c.width = 8;
    c.height = 8; // rows 4 units tall, centred on z = 10
    const auto r = render(objs, c, withAovs());
    CHECK(allFinite(r.image));
    for (int y = 0; y < 8; ++y) {
        const double z = c.ray(0.5, y + 0.5).origin[2];
        const float alpha = r.image.rgba[4 * size_t(y) * 8 + 3];
        if (z < 9.5) CHECK(alpha == 1.0f);  // hits the x = -10 face
        if (z > 10.5) CHECK(alpha == 0.0f); // passes above
    }
}

TEST_CASE("an object 1e5 world units from the origin") {
    const Vec3d c(1e5, -1e5, 1e5);
    auto obj = makeObject(Sphere{c, 4.0}, 0.25);
    std::vector<RenderObject> objs;
    objs.push_back(std::move(obj));
    const Camera cam = lookCamera(c + Vec3d(0, 0, 20), c, 33, 33, 30.0);
    const auto r = render(objs, cam, withAovs());
    CHECK(centreDepth(r) == doctest::Approx(16.0).epsilon(1e-4));
    CHECK(r.stats.objects[0].hitErrorMaxVoxels < 0.05);
    CHECK(r.stats.objects[0].normalErrorDeg.max < 2.0);
    CHECK(allFinite(r.image));
}

TEST_CASE("an empty scene and an empty grid render the background") {
    RenderSettings s = withAovs();
    s.background = {0.1, 0.2, 0.3, 1.0};
    const Camera cam = lookCamera(Vec3d(0, 0, 10), Vec3d(0), 7, 5);
    const auto r = render({}, cam, s);
    CHECK(r.stats.rays == 35);
    for (size_t i = 0; i < 35; ++i) {
        CHECK(r.image.rgba[4 * i + 0] == doctest::Approx(0.1));
        CHECK(r.image.rgba[4 * i + 3] == 1.0f);
    }
    // A sphere smaller than a voxel: no voxel centre inside, so an empty band.
    std::vector<RenderObject> objs;
    objs.push_back(makeObject(Sphere{Vec3d(0.5, 0.5, 0.5), 0.1}, 1.0));
    const auto r2 = render(objs, cam, s);
    CHECK(r2.stats.objects[0].hits == 0);
    CHECK(allFinite(r2.image));
}

TEST_CASE("1x1 and 4096x1 images") {
    std::vector<RenderObject> objs;
    objs.push_back(makeObject(Sphere{Vec3d(0), 3.0}, 0.5));
    const auto r1 = render(objs, lookCamera(Vec3d(0, 0, 10), Vec3d(0), 1, 1), withAovs());
    CHECK(r1.image.rgba.size() == 4);
    CHECK(r1.image.depth[0] == doctest::Approx(7.0).epsilon(1e-3));
    const auto r2 = render(objs, lookCamera(Vec3d(0, 0, 10), Vec3d(0), 4096, 1, 40.0), withAovs());
    CHECK(r2.image.rgba.size() == 4096 * 4);
    CHECK(allFinite(r2.image));
    long hits = 0;
    for (int x = 0; x < 4096; ++x) hits += r2.image.rgba[4 * x + 3] > 0.0f;
    // Angular half-width of the sphere is asin(3/10) = 17.46 deg of the 20 deg half fov.
    const double expected = 4096.0 * std::tan(std::asin(0.3)) / std::tan(20.0 * M_PI / 180.0);
    CHECK(std::abs(hits - expected) < 8);
}

TEST_CASE("fp8 and fp16 grids render like float within their error bound") {
    const Sphere sph{Vec3d(0), 10.0};
    const Camera cam = lookCamera(Vec3d(5, 8, 30), Vec3d(0), 64, 48, 40.0);
    RenderResult res[3];
    const Encoding encs[3] = {Encoding::Float, Encoding::Fp16, Encoding::Fp8};
    for (int i = 0; i < 3; ++i) {
        std::vector<RenderObject> objs;
        objs.push_back(makeObject(sph, 0.5, encs[i]));
        res[i] = render(objs, cam, withAovs());
        CHECK(allFinite(res[i].image));
        CHECK(res[i].stats.objects[0].hits > 1000);
    }
    CHECK(res[1].stats.objects[0].hits == res[0].stats.objects[0].hits);
    // fp8 stores distances to 3/255 voxel: hits within that, normals within a degree or two.
    CHECK(res[2].stats.objects[0].hitErrorMaxVoxels < res[0].stats.objects[0].hitErrorMaxVoxels + 0.05);
    CHECK(res[2].stats.objects[0].normalErrorDeg.mean < 2.0);
    CHECK(res[1].stats.objects[0].hitErrorMaxVoxels < res[0].stats.objects[0].hitErrorMaxVoxels + 1e-3);
}

TEST_CASE("1 and N threads give bit-identical images and statistics") {
    std::vector<RenderObject> objs;
    objs.push_back(makeObject(Box{Vec3d(0), Vec3d(12), Vec3d(30, 40, 0)}, 0.5, Encoding::Float, {}, 0.6, "box"));
    objs.push_back(makeObject(Torus{Vec3d(2, 1, -3), 8.0, 2.0, Vec3d(0, 1, 0.3)}, 0.5, Encoding::Fp8, {}, 1.0, "torus"));
    const Camera cam = lookCamera(Vec3d(20, 15, 35), Vec3d(0), 80, 60, 45.0);
    RenderSettings s = withAovs();
    s.samples = 4;
    RenderResult a, b;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        a = render(objs, cam, s);
    }
    b = render(objs, cam, s);
    s.threaded = false;
    const RenderResult c = render(objs, cam, s);
    REQUIRE(a.image.rgba.size() == b.image.rgba.size());
    CHECK(std::memcmp(a.image.rgba.data(), b.image.rgba.data(), a.image.rgba.size() * 4) == 0);
    CHECK(std::memcmp(a.image.rgba.data(), c.image.rgba.data(), a.image.rgba.size() * 4) == 0);
    CHECK(std::memcmp(a.image.depth.data(), b.image.depth.data(), a.image.depth.size() * 4) == 0);
    for (size_t k = 0; k < 2; ++k) {
        CHECK(a.stats.objects[k].hits == b.stats.objects[k].hits);
        CHECK(a.stats.objects[k].normalErrorDeg.mean == b.stats.objects[k].normalErrorDeg.mean);
        CHECK(a.stats.objects[k].normalErrorDeg.p95 == b.stats.objects[k].normalErrorDeg.p95);
    }
    CHECK(allFinite(a.image));
}

TEST_CASE("transparent objects composite front to back") {
    // A sphere of opacity 0.5: the centre ray crosses two surfaces -> alpha 0.75.
    std::vector<RenderObject> objs;
    objs.push_back(makeObject(Sphere{Vec3d(0), 5.0}, 0.5, Encoding::Float, {}, 0.5));
    const Camera cam = lookCamera(Vec3d(0, 0, 20), Vec3d(0), 9, 9, 10.0);
    const auto r = render(objs, cam, withAovs());
    const size_t c = 4 * 40;
    CHECK(r.image.rgba[c + 3] == doctest::Approx(0.75).epsilon(1e-6));
    CHECK(r.stats.objects[0].hits == 2 * 81);
    // Behind it an opaque box: alpha 1, colour a mix of both.
    objs.push_back(makeObject(Box{Vec3d(0, 0, -10), Vec3d(30, 30, 2), Vec3d(0)}, 0.5, Encoding::Float, {}, 1.0, "wall"));
    const auto r2 = render(objs, cam, withAovs());
    CHECK(r2.image.rgba[c + 3] == doctest::Approx(1.0));
    CHECK(r2.stats.objects[1].hits == 81);
    // Early termination: opacity 0.995 stops after the first surface (accumulated >= 0.99).
    std::vector<RenderObject> o3;
    o3.push_back(makeObject(Sphere{Vec3d(0), 5.0}, 0.5, Encoding::Float, {}, 0.995));
    const auto r3 = render(o3, cam, withAovs());
    CHECK(r3.stats.objects[0].hits == 81);
}

TEST_CASE("camera framing: no camera frames the scene's bounding box") {
    std::vector<RenderObject> objs;
    objs.push_back(makeObject(Sphere{Vec3d(100, 50, -20), 6.0}, 0.5));
    const Camera cam = makeCamera(CameraSpec{}, 64, 48, sceneBounds(objs));
    const auto r = render(objs, cam, withAovs());
    long hits = 0;
    bool edge = false;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 64; ++x) {
            const bool h = r.image.rgba[4 * (size_t(y) * 64 + x) + 3] > 0.0f;
            hits += h;
            if (h && (x == 0 || y == 0 || x == 63 || y == 47)) edge = true;
        }
    CHECK(hits > 200);
    CHECK_FALSE(edge);
    CameraSpec same;
    same.eye = Vec3d(1);
    same.lookAt = Vec3d(1);
    CHECK_THROWS_AS(makeCamera(same, 4, 4, BBoxd()), UserError);
}

TEST_CASE("the start-depth prepass changes no hit") {
    // Every first hit (depth AOV) and colour must match the march from the grid's box:
    // perspective and orthographic, supersampled, a camera inside, transparent layers,
    // a thin grazing plate, a tiny sphere.
    std::vector<RenderObject> objs;
    objs.push_back(makeObject(Sphere{Vec3d(0.3, -0.2, 0.1), 4.0}, 0.25, Encoding::Float, {}, 0.5, "glass"));
    objs.push_back(makeObject(Torus{Vec3d(6, 1, -2), 3.0, 0.8, Vec3d(0, 0.3, 1)}, 0.2, Encoding::Fp8));
    objs.push_back(makeObject(Box{Vec3d(-5, 2, -6), Vec3d(8, 0.7, 6), Vec3d(10, 20, 5)}, 0.25));
    objs.push_back(makeObject(Sphere{Vec3d(-3, -3, 2), 0.4}, 0.25));
    struct View {
        Camera cam;
        int samples;
    };
    const std::vector<View> views = {
        {lookCamera(Vec3d(3, 4, 25), Vec3d(0), 96, 64, 40.0), 1},
        {lookCamera(Vec3d(-20, 6, 10), Vec3d(1, 0, -1), 64, 48, 50.0), 4},
        {lookCamera(Vec3d(2, 30, 3), Vec3d(0), 80, 80, 30, true, 24.0), 1},
        {lookCamera(Vec3d(0.3, -0.2, 0.1), Vec3d(6, 1, -2), 64, 40, 100.0), 1}, // inside the sphere
        {lookCamera(Vec3d(-5, 2.0, 40), Vec3d(-5, 2.0, -6), 64, 40, 30.0), 1},  // grazing the plate
    };
    for (size_t v = 0; v < views.size(); ++v) {
        CAPTURE(v);
        RenderSettings on = withAovs(), off = withAovs();
        on.samples = off.samples = views[v].samples;
        off.startRaster = false;
        const auto a = render(objs, views[v].cam, on), b = render(objs, views[v].cam, off);
        REQUIRE(allFinite(a.image));
        long long hitsA = 0, hitsB = 0;
        for (size_t k = 0; k < objs.size(); ++k) {
            hitsA += a.stats.objects[k].hits;
            hitsB += b.stats.objects[k].hits;
        }
        CHECK(hitsA == hitsB);
        CHECK(hitsA > 100);
        double maxDepth = 0.0, maxRgba = 0.0;
        for (size_t i = 0; i < a.image.depth.size(); ++i) maxDepth = std::max(maxDepth, double(std::abs(a.image.depth[i] - b.image.depth[i])));
        for (size_t i = 0; i < a.image.rgba.size(); ++i) maxRgba = std::max(maxRgba, double(std::abs(a.image.rgba[i] - b.image.rgba[i])));
        CHECK(maxDepth < 1e-5);
        CHECK(maxRgba < 1e-4);
    }
}

TEST_CASE("the one-opaque-object path changes no pixel") {
    // A scene of one opaque object skips traceSample()'s compositing loop (and with
    // one sample marches pixels in groups, Marcher::marchN); every buffer and
    // statistic must be bit-identical to the general path: float and fp8
    // grids, analytic errors, supersampling, a camera inside, orthographic, a grazing
    // plate, a background colour.
    struct Case {
        RenderObject obj;
        Camera cam;
        int samples;
    };
    std::vector<Case> cases;
    cases.push_back({makeObject(Sphere{Vec3d(0.3, -0.2, 0.1), 4.0}, 0.25), lookCamera(Vec3d(3, 4, 25), Vec3d(0), 96, 64, 40.0), 1});
    cases.push_back({makeObject(Torus{Vec3d(6, 1, -2), 3.0, 0.8, Vec3d(0, 0.3, 1)}, 0.2, Encoding::Fp8),
                     lookCamera(Vec3d(-20, 6, 10), Vec3d(6, 1, -2), 64, 48, 30.0), 4});
    cases.push_back({makeObject(Sphere{Vec3d(0.3, -0.2, 0.1), 4.0}, 0.25), lookCamera(Vec3d(0.3, -0.2, 0.1), Vec3d(6, 1, -2), 64, 40, 100.0), 1});
    cases.push_back({makeObject(Box{Vec3d(-5, 2, -6), Vec3d(8, 0.7, 6), Vec3d(10, 20, 5)}, 0.25),
                     lookCamera(Vec3d(-5, 2.0, 40), Vec3d(-5, 2.0, -6), 64, 40, 30.0), 1});
    cases.push_back({makeObject(Sphere{Vec3d(-3, -3, 2), 0.4}, 0.25), lookCamera(Vec3d(2, 30, 3), Vec3d(-3, -3, 2), 80, 80, 30, true, 3.0), 2});
    // An odd width: the last tile's rows end in a group of 1 (61 = 3 * 16 + 13).
    cases.push_back({makeObject(Sphere{Vec3d(0.3, -0.2, 0.1), 4.0}, 0.25), lookCamera(Vec3d(3, 4, 25), Vec3d(0), 61, 37, 40.0), 1});
    for (size_t v = 0; v < cases.size(); ++v) {
        CAPTURE(v);
        std::vector<RenderObject> objs;
        objs.push_back(std::move(cases[v].obj));
        RenderSettings fast = withAovs(), general = withAovs();
        fast.samples = general.samples = cases[v].samples;
        fast.background = general.background = {0.1, 0.2, 0.3, 0.5};
        general.oneObjectPath = false;
        const auto a = render(objs, cases[v].cam, fast), b = render(objs, cases[v].cam, general);
        REQUIRE(allFinite(a.image));
        CHECK(a.stats.objects[0].hits > 50);
        CHECK(a.stats.objects[0].hits == b.stats.objects[0].hits);
        CHECK(a.stats.objects[0].irregular == b.stats.objects[0].irregular);
        CHECK(a.stats.objects[0].normalErrorDeg.mean == b.stats.objects[0].normalErrorDeg.mean);
        CHECK(a.stats.objects[0].normalErrorDeg.p95 == b.stats.objects[0].normalErrorDeg.p95);
        CHECK(a.stats.objects[0].hitErrorMaxVoxels == b.stats.objects[0].hitErrorMaxVoxels);
        CHECK(a.image.rgba == b.image.rgba);
        CHECK(a.image.depth == b.image.depth);
        CHECK(a.image.normal == b.image.normal);
        CHECK(a.image.error == b.image.error);
        CHECK(a.image.irregular == b.image.irregular);
        // No AOV: with one sample the plain pixel loop (renderTile<true>), the same RGBA and statistics.
        RenderSettings plain = fast;
        plain.aov = AovFlags{};
        const auto c = render(objs, cases[v].cam, plain);
        CHECK(c.stats.work.generalPixelLoop == (cases[v].samples > 1));
        CHECK(a.stats.work.generalPixelLoop); // AOVs asked
        CHECK(c.image.rgba == a.image.rgba);
        CHECK(c.stats.objects[0].hits == a.stats.objects[0].hits);
        CHECK(c.stats.objects[0].normalErrorDeg.mean == a.stats.objects[0].normalErrorDeg.mean);
    }
}

TEST_CASE("half RGBA handed over band by band equals the stored half image, for 1 and 2 threads") {
    // RenderSettings::halfBands: every 16-line band exactly once, with its first
    // line and line count, the bits of the whole-image half storage; the image's
    // own buffer stays empty. A height with a short last band, and one band.
    std::vector<RenderObject> objs;
    objs.push_back(makeObject(Sphere{Vec3d(0.3, -0.2, 0.1), 4.0}, 0.25));
    for (const int height : {37, 16, 5}) {
        for (const bool threaded : {false, true}) {
            CAPTURE(height);
            CAPTURE(threaded);
            const Camera cam = lookCamera(Vec3d(3, 4, 25), Vec3d(0), 83, height, 40.0);
            RenderSettings h;
            h.halfRgba = true;
            h.threaded = threaded;
            const auto whole = render(objs, cam, h);
            std::vector<uint16_t> got(whole.image.rgbaHalf.size(), 0);
            std::vector<int> calls((height + kRenderBandLines - 1) / kRenderBandLines, 0);
            std::mutex m;
            h.halfBands = [&](int y0, int lines, const uint16_t* bits) {
                std::lock_guard<std::mutex> lock(m);
                REQUIRE(y0 % kRenderBandLines == 0);
                REQUIRE(lines == std::min(kRenderBandLines, height - y0));
                ++calls[size_t(y0 / kRenderBandLines)];
                std::copy(bits, bits + size_t(83) * lines * 4, got.begin() + std::ptrdiff_t(size_t(y0) * 83 * 4));
            };
            const auto banded = render(objs, cam, h);
            CHECK(banded.image.rgbaHalf.empty());
            CHECK(banded.image.rgba.empty());
            for (const int c : calls) CHECK(c == 1);
            CHECK(got == std::vector<uint16_t>(whole.image.rgbaHalf.begin(), whole.image.rgbaHalf.end()));
            CHECK(banded.stats.objects[0].hits == whole.stats.objects[0].hits);
            size_t lit = 0;
            for (size_t i = 3; i < got.size(); i += 4) lit += got[i] != 0;
            CHECK(lit > 50);
        }
    }
}

TEST_CASE("half RGBA storage holds the float image's values rounded to half") {
    // RenderSettings::halfRgba keeps only half bits (what the EXR writer would
    // round the float image to): every value must equal Imath's rounding of the
    // float render, with supersampling and a background colour.
    std::vector<RenderObject> objs;
    objs.push_back(makeObject(Sphere{Vec3d(0.3, -0.2, 0.1), 4.0}, 0.25));
    const Camera cam = lookCamera(Vec3d(3, 4, 25), Vec3d(0), 96, 64, 40.0);
    RenderSettings f, h;
    f.samples = h.samples = 2;
    f.background = h.background = {0.1, 0.2, 0.3, 0.5};
    h.halfRgba = true;
    const auto a = render(objs, cam, f), b = render(objs, cam, h);
    REQUIRE(a.image.rgba.size() == 96 * 64 * 4);
    REQUIRE(b.image.rgbaHalf.size() == a.image.rgba.size());
    CHECK(b.image.rgba.empty());
    size_t bad = 0, covered = 0;
    for (size_t i = 0; i < a.image.rgba.size(); ++i) {
        bad += b.image.rgbaHalf[i] != Imath::half(a.image.rgba[i]).bits();
        covered += i % 4 == 3 && a.image.rgba[i] > 0.9f;
    }
    CHECK(bad == 0);
    CHECK(covered > 500);
    CHECK(a.stats.objects[0].hits == b.stats.objects[0].hits);
}
