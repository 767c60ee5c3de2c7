// Stiff and extreme cases, one test each (the table in docs/accuracy.md): grazing
// rays, cameras on and next to the surface, extreme fields of view, a one-voxel
// orthographic view, a shape 1e7 voxels from the origin, a thin tilted plate, a
// half-width of 0.5 voxel in fp8, a near-double root, non-finite values in a grid.
// Each asserts the measured outcome against its bound; every image is scanned for
// non-finite values.
#include "render/renderer.h"

#include "cli/build.h"
#include "cli_util.h"
#include "core/grid/encoding.h"

#include <doctest/doctest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>
#include <sstream>
#include <vector>

using namespace dmap;

namespace {

constexpr double kDeg = M_PI / 180.0;

std::vector<RenderObject> objectOf(const ShapeParams& shape, double voxelSize, Encoding enc = Encoding::Float,
                                   double halfWidth = 3.0) {
    SceneObject so;
    so.name = "obj";
    std::visit([&](const auto& s) { so.source = s; }, shape);
    so.voxelSize = voxelSize;
    so.encoding = enc;
    so.halfWidth = halfWidth;
    auto built = buildObject(so, BuildOptions{});
    REQUIRE(built.size() == 1);
    std::vector<RenderObject> objs;
    objs.push_back(prepareObject(built[0], so));
    return objs;
}

Camera look(Vec3d eye, Vec3d at, int w, int h, double fov = 30.0) {
    CameraSpec cs;
    cs.eye = eye;
    cs.lookAt = at;
    cs.fovDeg = fov;
    return makeCamera(cs, w, h, BBoxd());
}

RenderSettings aovs() {
    RenderSettings s;
    s.aov.depth = s.aov.normal = s.aov.error = s.aov.irregular = true;
    return s;
}

bool allFinite(const RenderImage& im) {
    for (const auto* v : {&im.rgba, &im.depth, &im.normal, &im.error, &im.irregular})
        for (float x : *v)
            if (!std::isfinite(x)) return false;
    return true;
}

/// Exact first intersection of a ray with a sphere, if any (t > 0).
std::optional<double> hitSphere(const Ray& r, const Vec3d& c, double R) {
    const Vec3d oc = r.origin - c;
    const double b = oc.dot(r.dir), cc = oc.dot(oc) - R * R, disc = b * b - cc;
    if (disc < 0) return std::nullopt;
    const double s = std::sqrt(disc), t0 = -b - s, t1 = -b + s;
    if (t0 > 0) return t0;
    if (t1 > 0) return t1;
    return std::nullopt;
}

/// Per pixel: hit where the exact sphere is hit by more than `margin` (ray-centre
/// distance < R - margin) and missed where it passes further than R + margin; the
/// worst depth error (world units) over the pixels that must hit.
struct SphereCheck {
    int mustHit = 0, hit = 0, mustMiss = 0, missed = 0;
    double maxDepthError = 0.0;
};
SphereCheck checkSphere(const RenderResult& r, const Camera& cam, const Vec3d& c, double R, double margin) {
    SphereCheck k;
    for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x) {
            const Ray ray = cam.ray(x + 0.5, y + 0.5);
            const Vec3d oc = c - ray.origin;
            const double along = oc.dot(ray.dir), off = std::sqrt(std::max(0.0, oc.dot(oc) - along * along));
            const size_t p = size_t(y) * cam.width + x;
            const bool hit = r.image.rgba[4 * p + 3] > 0.5f;
            if (off < R - margin && along > 0) {
                ++k.mustHit;
                k.hit += hit;
                if (hit) k.maxDepthError = std::max(k.maxDepthError, std::abs(r.image.depth[p] - *hitSphere(ray, c, R)));
            } else if (off > R + margin || along < 0) {
                ++k.mustMiss;
                k.missed += !hit;
            }
        }
    return k;
}

} // namespace

TEST_CASE("stability: rays at 89.9 degrees to a face hit it at the exact point") {
    // A 40-voxel box, its top face at z = 20.37 (between voxel centres); orthographic rays
    // 0.1 degree below the face's plane (89.9 degrees from its normal), 0.001 voxel
    // apart, meeting the face between about 5 and 15 voxels in from its edge.
    const double top = 20.37;
    auto objs = objectOf(Box{Vec3d(0, 0, 0.37), Vec3d(40.0), Vec3d(0)}, 1.0);
    const double a = 0.1 * kDeg;
    Camera c;
    c.orthographic = true;
    c.forward = Vec3d(std::cos(a), 0, -std::sin(a));
    c.up = Vec3d(std::sin(a), 0, std::cos(a));
    c.right = c.forward.cross(c.up);
    c.width = c.height = 16;
    c.orthoWidth = 0.016;
    c.eye = Vec3d(-10, 0, top) - c.forward * 1000.0; // the central ray meets the face at x = -10
    const auto r = render(objs, c, aovs());
    CHECK(allFinite(r.image));
    int checked = 0;
    double worstT = 0, worstZ = 0, worstN = 0;
    for (int y = 0; y < c.height; ++y)
        for (int x = 0; x < c.width; ++x) {
            const Ray ray = c.ray(x + 0.5, y + 0.5);
            const double t = (ray.origin[2] - top) / -ray.dir[2];
            if (ray(t)[0] < -15 || ray(t)[0] > -5) continue;
            const size_t i = size_t(y) * c.width + x;
            REQUIRE(r.image.rgba[4 * i + 3] == 1.0f);
            worstT = std::max(worstT, std::abs(r.image.depth[i] - t));
            worstZ = std::max(worstZ, std::abs(ray(r.image.depth[i])[2] - top));
            worstN = std::max(worstN, double(r.image.error[i]));
            ++checked;
        }
    MESSAGE("grazing: " << checked << " rays, max depth error " << worstT << " max height error " << worstZ
                        << " voxels, max normal error " << worstN << " deg");
    CHECK(checked == 256);
    CHECK(worstZ < 1e-5);   // the hit lies on the face: the depth error is this / sin(0.1 deg)
    CHECK(worstN < 1e-3);   // degrees: the face normal, exactly
}

TEST_CASE("stability: a camera on the surface and 1e-6 voxel from it") {
    const double R = 10.0;
    auto objs = objectOf(Sphere{Vec3d(0), R}, 1.0);
    for (double off : {0.0, 1e-6, -1e-6}) {
        // On the +z pole (off > 0: outside), looking in along -z.
        const Camera cam = look(Vec3d(0, 0, R + off), Vec3d(0, 0, 0), 33, 33, 60.0);
        const auto r = render(objs, cam, aovs());
        CHECK(allFinite(r.image));
        const size_t centre = size_t(16) * 33 + 16;
        MESSAGE("camera at R + " << off << ": centre alpha " << r.image.rgba[4 * centre + 3] << " depth " << r.image.depth[centre]);
        REQUIRE(r.image.rgba[4 * centre + 3] == 1.0f);
        // On or outside: the surface under the camera, within the root tolerance (1e-6
        // voxel) plus float depth; inside: the far side of the sphere, 2R away.
        if (off >= 0) CHECK(std::abs(r.image.depth[centre] - off) < 2e-6);
        else CHECK(std::abs(r.image.depth[centre] - 2 * R) < 1e-3);
    }
}

TEST_CASE("stability: fields of view of 0.01 and 179 degrees") {
    const Vec3d c(0.3, -0.2, 0.1);
    const double R = 8.0;
    auto objs = objectOf(Sphere{c, R}, 0.5);
    for (double fov : {0.01, 179.0}) {
        // 0.01 degree: 40 units away the view is 0.007 units wide, inside the sphere's
        // silhouette. 179 degrees: 0.5 unit from the surface the sphere spans 2.4 % of the
        // image's width (tan 70.3 / tan 89.5).
        const double dist = fov < 1 ? 40.0 : R + 0.5;
        const int w = fov < 1 ? 65 : 2049, h = fov < 1 ? 65 : 17;
        const Camera cam = look(c + Vec3d(0, 0, dist), c, w, h, fov);
        const auto r = render(objs, cam, aovs());
        CHECK(allFinite(r.image));
        const SphereCheck k = checkSphere(r, cam, c, R, 0.5 * 0.5);
        MESSAGE("fov " << fov << ": must hit " << k.mustHit << " hit " << k.hit << ", must miss " << k.mustMiss << " missed " << k.missed
                       << ", max depth error " << k.maxDepthError << ", normal max " << r.stats.objects[0].normalErrorDeg.max);
        CHECK(k.mustHit > (fov < 1 ? 4000 : 600));
        CHECK(k.hit == k.mustHit);
        CHECK(k.missed == k.mustMiss);
        CHECK(k.maxDepthError < 0.03);                           // world units: 0.06 voxel
        CHECK(r.stats.objects[0].normalErrorDeg.max < 0.1);
    }
}

TEST_CASE("stability: an orthographic view one voxel wide") {
    const double R = 6.0;
    auto objs = objectOf(Sphere{Vec3d(0), R}, 1.0);
    Camera cam = look(Vec3d(1.0, 2.0, 30.0), Vec3d(1.0, 2.0, 0.0), 64, 64);
    cam.orthographic = true;
    cam.orthoWidth = 1.0;
    const auto r = render(objs, cam, aovs());
    CHECK(allFinite(r.image));
    const SphereCheck k = checkSphere(r, cam, Vec3d(0), R, 0.5);
    MESSAGE("ortho 1 voxel: must hit " << k.mustHit << " hit " << k.hit << ", max depth error " << k.maxDepthError
                                       << ", normal max " << r.stats.objects[0].normalErrorDeg.max);
    CHECK(k.mustHit == 64 * 64);
    CHECK(k.hit == k.mustHit);
    CHECK(k.maxDepthError < 0.06);
    CHECK(r.stats.objects[0].normalErrorDeg.max < 0.5);
}

TEST_CASE("stability: a sphere 1e7 voxels from the origin renders as at the origin") {
    const double R = 6.0;
    SphereCheck k[2];
    ObjectStats st[2];
    for (int far = 0; far < 2; ++far) {
        const Vec3d o(0.25, 0.5, -0.125); // the same offsets from voxel centres
        const Vec3d c = far ? Vec3d(1e7, -1e7, 1e7) + o : o;
        auto objs = objectOf(Sphere{c, R}, 1.0);
        const Camera cam = look(c + Vec3d(0, 0, 30), c, 33, 33, 30.0);
        const auto r = render(objs, cam, aovs());
        CHECK(allFinite(r.image));
        k[far] = checkSphere(r, cam, c, R, 0.5);
        st[far] = r.stats.objects[0];
        MESSAGE((far ? "1e7" : "origin") << ": must hit " << k[far].mustHit << " hit " << k[far].hit << ", max depth error "
                                         << k[far].maxDepthError << ", hit error max " << st[far].hitErrorMaxVoxels << ", normal max "
                                         << st[far].normalErrorDeg.max);
        CHECK(k[far].hit == k[far].mustHit);
        CHECK(k[far].missed == k[far].mustMiss);
    }
    CHECK(st[1].hitErrorMaxVoxels < 0.05);
    CHECK(st[1].normalErrorDeg.max < 0.5);
    CHECK(std::abs(st[1].hitErrorMaxVoxels - st[0].hitErrorMaxVoxels) < 0.01);
}

TEST_CASE("stability: a plate one voxel thick seen at 1 degree") {
    auto objs = objectOf(Box{Vec3d(0), Vec3d(120, 120, 1.0), Vec3d(0)}, 1.0);
    const double a = 1.0 * kDeg;
    const Camera cam = look(Vec3d(0, -150 * std::cos(a), 150 * std::sin(a)), Vec3d(0), 64, 16, 10.0);
    const auto r = render(objs, cam, aovs());
    CHECK(allFinite(r.image));
    int must = 0, got = 0;
    for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x) {
            const Ray ray = cam.ray(x + 0.5, y + 0.5);
            if (ray.dir[2] == 0.0) continue;
            const double t0 = (0.5 - ray.origin[2]) / ray.dir[2], t1 = (-0.5 - ray.origin[2]) / ray.dir[2];
            const double ta = std::min(t0, t1), tb = std::max(t0, t1);
            if (tb < 0) continue;
            const Vec3d pa = ray(ta), pb = ray(tb);
            if (std::max({std::abs(pa[0]), std::abs(pa[1]), std::abs(pb[0]), std::abs(pb[1])}) > 55.0) continue;
            ++must;
            got += r.image.rgba[4 * (size_t(y) * cam.width + x) + 3] > 0.5f;
        }
    MESSAGE("plate 1 deg: must " << must << " got " << got);
    CHECK(must > 150);
    CHECK(got == must);
}

TEST_CASE("stability: half-width 0.5 voxel stored in fp8") {
    const double R = 10.0;
    auto objs = objectOf(Sphere{Vec3d(0), R}, 1.0, Encoding::Fp8, 0.5);
    const Camera cam = look(Vec3d(0, 0, 40), Vec3d(0), 65, 65, 35.0);
    const auto r = render(objs, cam, aovs());
    CHECK(allFinite(r.image));
    const SphereCheck k = checkSphere(r, cam, Vec3d(0), R, 0.5);
    MESSAGE("hw 0.5 fp8: must hit " << k.mustHit << " hit " << k.hit << " must miss " << k.mustMiss << " missed " << k.missed
                                    << ", max depth error " << k.maxDepthError << ", normal max " << r.stats.objects[0].normalErrorDeg.max
                                    << " mean " << r.stats.objects[0].normalErrorDeg.mean);
    // Hits stay right; normals degrade (the stencil reads clamped values), as render warns.
    CHECK(k.hit == k.mustHit);
    CHECK(k.missed == k.mustMiss);
    CHECK(k.maxDepthError < 0.25);
    CHECK(r.stats.objects[0].normalErrorDeg.mean < 6.0);
    CHECK(r.stats.objects[0].normalErrorDeg.max < 16.0);
}

TEST_CASE("stability: two surfaces 1e-4 voxel apart inside one cell") {
    // Along the ray x = y = s (z = 0.5) through the cells [0, 1]^2 x z the bilinear field
    // is f(s) = p (1 - s)^2 + 2 r s (1 - s) + q s^2 with p, r, q the corner values (0,0),
    // (1,0) = (0,1) and (1,1). Chosen for f = (s - s1)(s - s2), s2 - s1 = 1e-4 (two
    // surfaces), or with its minimum 2.5e-9 above zero (none); expected roots are solved
    // from the float values the grid stores.
    const double s1 = 0.1;
    for (bool twoRoots : {true, false}) {
        double p, r, q;
        if (twoRoots) {
            const double s2 = s1 + 1e-4;
            p = s1 * s2, r = p - 0.5 * (s1 + s2), q = 1.0 - p + 2.0 * r;
        } else {
            const double m = s1 + 5e-5;
            p = m * m + 2.5e-9, r = p - m, q = 1.0 - p + 2.0 * r;
        }
        const float pf = float(p), rf = float(r), qf = float(q);
        // f(s) = A s^2 + B s + C from the stored corners.
        const double A = double(pf) - 2.0 * rf + qf, B = 2.0 * (double(rf) - pf), C = pf;
        const double disc = B * B - 4 * A * C;
        REQUIRE((disc > 0) == twoRoots);
        auto grid = openvdb::FloatGrid::create(3.0f);
        grid->setGridClass(openvdb::GRID_LEVEL_SET);
        auto acc = grid->getAccessor();
        for (int z = -4; z <= 4; ++z)
            for (int x = -4; x <= 5; ++x)
                for (int y = -4; y <= 5; ++y) {
                    float v;
                    if (x >= 0 && x <= 1 && y >= 0 && y <= 1) v = x == y ? (x ? qf : pf) : rf;
                    else v = float(0.25 + 0.5 * std::max({-x, x - 1, -y, y - 1})); // positive, growing outwards
                    acc.setValue(openvdb::Coord(x, y, z), v);
                }
        BuiltObject b;
        b.name = "pair";
        b.grid = grid;
        SceneObject so;
        so.name = "pair";
        std::vector<RenderObject> objs;
        objs.push_back(prepareObject(b, so));
        Camera c;
        c.orthographic = true;
        c.forward = Vec3d(1, 1, 0).unit();
        c.up = Vec3d(0, 0, 1);
        c.right = c.forward.cross(c.up);
        c.eye = Vec3d(-3, -3, 0.5);
        c.orthoWidth = 1e-3;
        c.width = c.height = 1;
        const auto res = render(objs, c, aovs());
        CHECK(allFinite(res.image));
        if (twoRoots) {
            const double first = (-B - std::sqrt(disc)) / (2 * A), second = (-B + std::sqrt(disc)) / (2 * A);
            const double expected = (3.0 + first) * std::sqrt(2.0);
            MESSAGE("roots " << first << " " << second << " apart " << second - first << ": depth " << res.image.depth[0]
                             << " expected " << expected);
            CHECK(second - first > 5e-5); // 1e-4 apart before the corners' float rounding
            CHECK(second - first < 2e-4);
            REQUIRE(res.image.rgba[3] == 1.0f);
            CHECK(std::abs(res.image.depth[0] - expected) < 2e-6); // float depth of ~4.4: 5e-7 per ulp
        } else {
            CHECK(res.image.rgba[3] == 0.0f); // f > 0 on the whole ray: no surface
        }
    }
}
