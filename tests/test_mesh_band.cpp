// dmap's exact mesh band engine (core/mesh/mesh_band.h): every band value against an
// independent brute-force distance, the active set exactly |d| < band, and the
// ray-crossing sign on lattice-aligned meshes (lines through edges and vertices),
// unions, inward-oriented meshes, and everywhere beyond the band.
#include "core/mesh/mesh_band.h"
#include "core/mesh/mesh_bvh.h"
#include "core/mesh/mesh_sdf.h"
#include "core/analytic/shapes.h"
#include "mesh_test_util.h"

#include <doctest/doctest.h>

#include <cmath>
#include <functional>
#include <map>
#include <random>

using namespace dmap;
using openvdb::Vec3I;
using dmap::test::append;
using dmap::test::boxMesh;

namespace {

/// A closed, bumpy sphere: a subdivided octahedron with random radial jitter.
TriangleMesh bumpySphere(const Vec3d& centre, double radius, int levels, double jitter, unsigned seed) {
    TriangleMesh m;
    m.points = {Vec3d(1, 0, 0), Vec3d(-1, 0, 0), Vec3d(0, 1, 0), Vec3d(0, -1, 0), Vec3d(0, 0, 1), Vec3d(0, 0, -1)};
    m.triangles = {Vec3I(0, 2, 4), Vec3I(2, 1, 4), Vec3I(1, 3, 4), Vec3I(3, 0, 4),
                   Vec3I(2, 0, 5), Vec3I(1, 2, 5), Vec3I(3, 1, 5), Vec3I(0, 3, 5)};
    for (int level = 0; level < levels; ++level) {
        std::vector<Vec3I> next;
        std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
        auto midpoint = [&](uint32_t a, uint32_t b) {
            const auto key = std::make_pair(std::min(a, b), std::max(a, b));
            auto it = mid.find(key);
            if (it != mid.end()) return it->second;
            m.points.push_back((m.points[a] + m.points[b]).unit());
            return mid[key] = uint32_t(m.points.size() - 1);
        };
        for (const auto& t : m.triangles) {
            const uint32_t ab = midpoint(t[0], t[1]), bc = midpoint(t[1], t[2]), ca = midpoint(t[2], t[0]);
            next.emplace_back(t[0], ab, ca);
            next.emplace_back(ab, t[1], bc);
            next.emplace_back(ca, bc, t[2]);
            next.emplace_back(ab, bc, ca);
        }
        m.triangles = next;
    }
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(1.0 - jitter, 1.0 + jitter);
    for (auto& p : m.points) p = centre + p * (radius * u(rng));
    return m;
}

MeshBandResult band(const TriangleMesh& m, SignMethod s, double vs, double hw,
                    MeshEngine engine = MeshEngine::Dmap, bool threaded = true) {
    MeshBandOptions o;
    o.voxelSize = vs;
    o.halfWidth = hw;
    o.sign = s;
    o.engine = engine;
    o.threaded = threaded;
    return meshToNarrowBand(m, o);
}

/// Every voxel of the box (active or not, tiles included) against a reference:
/// |value| within tol voxels where |reference| < band, the sign wherever
/// |reference| > 1e-6 voxel, and active exactly where |reference| < band.
struct Scan {
    uint64_t voxels = 0, wrongSign = 0, wrongActive = 0;
    double maxErrVoxels = 0.0;
};
Scan scan(const openvdb::FloatGrid& g, const openvdb::CoordBBox& box, const std::function<double(const Vec3d&)>& unsignedRef,
          const std::function<bool(const Vec3d&)>& inside) {
    Scan s;
    const double vs = g.voxelSize()[0], bg = g.background();
    auto acc = g.getConstAccessor();
    for (auto it = box.begin(); it; ++it) {
        const Vec3d p = g.transform().indexToWorld(*it);
        const double d = unsignedRef(p);
        const float v = acc.getValue(*it);
        ++s.voxels;
        // float(d) < bg is the engine's activity rule; the reference is exact in double.
        const bool shouldBeOn = float(d) < float(bg);
        if (acc.isValueOn(*it) != shouldBeOn) ++s.wrongActive;
        if (shouldBeOn) s.maxErrVoxels = std::max(s.maxErrVoxels, std::abs(std::abs(double(v)) - d) / vs);
        if (inside && d > 1e-6 * vs && (v < 0) != inside(p)) ++s.wrongSign;
    }
    return s;
}

} // namespace

TEST_CASE("point-triangle distance: regions, degenerate triangles") {
    const Vec3d a(0, 0, 0), b(4, 0, 0), c(0, 3, 0);
    CHECK(pointTriangleDistance(Vec3d(1, 1, 2), a, b, c) == doctest::Approx(2.0));  // face
    CHECK(pointTriangleDistance(Vec3d(-3, -4, 0), a, b, c) == doctest::Approx(5.0)); // vertex a
    CHECK(pointTriangleDistance(Vec3d(2, -1, 0), a, b, c) == doctest::Approx(1.0));  // edge ab
    // Edge bc: the line 3x + 4y = 12; (4, 3) is (12 + 12 - 12) / 5 = 2.4 away.
    CHECK(pointTriangleDistance(Vec3d(4, 3, 0), a, b, c) == doctest::Approx(2.4));
    // Zero-area triangles: a segment and a point.
    CHECK(pointTriangleDistance(Vec3d(1, 2, 0), a, b, Vec3d(2, 0, 0)) == doctest::Approx(2.0));
    CHECK(pointTriangleDistance(Vec3d(0, 0, 7), a, a, a) == doctest::Approx(7.0));
}

TEST_CASE("exact band: every voxel of a bumpy sphere against brute force, active exactly |d| < band") {
    // 512 triangles of 1 to 6 voxels across, so leaves see many candidates.
    const TriangleMesh m = bumpySphere(Vec3d(10.3, 9.8, 10.1), 8.0, 3, 0.08, 7);
    const TriangleBvh bvh(m.points, m.triangles);
    for (double hw : {0.5, 1.0, 3.0}) {
        CAPTURE(hw);
        const MeshBandResult r = band(m, SignMethod::Flood, 0.5, hw);
        const openvdb::CoordBBox box(openvdb::Coord(-6), openvdb::Coord(48));
        const Scan s = scan(*r.grid, box, [&](const Vec3d& p) { return bvh.distance(p); },
                            [&](const Vec3d& p) { return bvh.windingNumberExact(p) > 0.5; });
        CHECK(s.voxels == 55 * 55 * 55);
        CHECK(s.maxErrVoxels < 1e-5);
        CHECK(s.wrongActive == 0);
        CHECK(s.wrongSign == 0);
    }
}

TEST_CASE("ray-crossing sign: lattice lines through edges and vertices of an axis-aligned box") {
    // Vertices at voxel centres: lattice lines run along faces and through every
    // edge and corner, where a crossing must be counted by exactly one triangle.
    for (const Vec3d& size : {Vec3d(8, 8, 8), Vec3d(6, 10, 4), Vec3d(1, 1, 1)}) {
        CAPTURE(size);
        const Vec3d centre(20, 21, 22);
        const TriangleMesh m = boxMesh(centre, size, Vec3d(0.0));
        const AnalyticSdf sdf(Box{centre, size, Vec3d(0.0)});
        const MeshBandResult r = band(m, SignMethod::Flood, 1.0, 2.0);
        const openvdb::CoordBBox box(openvdb::Coord(0), openvdb::Coord(44));
        const Scan s = scan(*r.grid, box, [&](const Vec3d& p) { return std::abs(sdf.distance(p)); },
                            [&](const Vec3d& p) { return sdf.distance(p) < 0.0; });
        CHECK(s.maxErrVoxels < 1e-6);
        CHECK(s.wrongActive == 0);
        CHECK(s.wrongSign == 0);
    }
}

TEST_CASE("ray-crossing sign: union of overlapping shells, an inward-oriented mesh, a cavity") {
    const Vec3d c(20.3, 19.6, 20.2);
    const AnalyticSdf A(Box{c, Vec3d(16.0), Vec3d(0.0, 0.0, 25.0)});
    const AnalyticSdf B(Box{c + Vec3d(7.0, 3.0, 2.0), Vec3d(14.0), Vec3d(10.0, 0.0, 0.0)});
    TriangleMesh uni = boxMesh(c, Vec3d(16.0), Vec3d(0.0, 0.0, 25.0));
    const TriangleMesh second = boxMesh(c + Vec3d(7.0, 3.0, 2.0), Vec3d(14.0), Vec3d(10.0, 0.0, 0.0));
    append(uni, second);
    const openvdb::CoordBBox box(openvdb::Coord(-2), openvdb::Coord(42));
    const TriangleBvh bvh(uni.points, uni.triangles);
    auto dist = [&](const Vec3d& p) { return bvh.distance(p); };

    MeshBandResult r = band(uni, SignMethod::Flood, 1.0, 3.0);
    Scan s = scan(*r.grid, box, dist, [&](const Vec3d& p) { return std::min(A.distance(p), B.distance(p)) < 0.0; });
    CHECK(s.wrongSign == 0);
    CHECK(s.wrongActive == 0);
    CHECK(s.maxErrVoxels < 1e-5);

    TriangleMesh inward = uni; // every triangle reversed: still the same solid
    for (auto& t : inward.triangles) std::swap(t[1], t[2]);
    r = band(inward, SignMethod::Flood, 1.0, 3.0);
    s = scan(*r.grid, box, dist, [&](const Vec3d& p) { return std::min(A.distance(p), B.distance(p)) < 0.0; });
    CHECK(s.wrongSign == 0);

    // An outward box with an inverted box inside: a cavity (winding 1 - 1 = 0).
    TriangleMesh cav = boxMesh(c, Vec3d(24.0), Vec3d(0.0, 20.0, 0.0));
    const TriangleMesh hole = boxMesh(c, Vec3d(10.0), Vec3d(0.0, 20.0, 0.0));
    append(cav, hole, /*flip=*/true);
    const AnalyticSdf outer(Box{c, Vec3d(24.0), Vec3d(0.0, 20.0, 0.0)}), inner(Box{c, Vec3d(10.0), Vec3d(0.0, 20.0, 0.0)});
    r = band(cav, SignMethod::Flood, 1.0, 3.0);
    const TriangleBvh bvh2(cav.points, cav.triangles);
    s = scan(*r.grid, box, [&](const Vec3d& p) { return bvh2.distance(p); },
             [&](const Vec3d& p) { return std::max(outer.distance(p), -inner.distance(p)) < 0.0; });
    CHECK(s.wrongSign == 0);
    CHECK(s.wrongActive == 0);
}

TEST_CASE("both engines agree on the off-axis cube; 1 and N threads identical") {
    const Vec3d c(15.2, 14.9, 15.1);
    const TriangleMesh m = boxMesh(c, Vec3d(20.0), Vec3d(45.0, 45.0, 0.0));
    const AnalyticSdf sdf(Box{c, Vec3d(20.0), Vec3d(45.0, 45.0, 0.0)});
    const MeshBandResult d = band(m, SignMethod::Flood, 1.0, 3.0), o = band(m, SignMethod::Flood, 1.0, 3.0, MeshEngine::OpenVdb);
    const MeshBandResult d1 = band(m, SignMethod::Flood, 1.0, 3.0, MeshEngine::Dmap, false);
    uint64_t diff = 0;
    auto acc1 = d1.grid->getConstAccessor();
    for (auto it = d.grid->tree().cbeginValueAll(); it; ++it)
        if (acc1.getValue(it.getCoord()) != *it) ++diff;
    CHECK(diff == 0);
    CHECK(d.grid->tree().hasSameTopology(d1.grid->tree()));
    double maxDiff = 0.0, maxErr = 0.0;
    auto acc = o.grid->getConstAccessor();
    for (auto it = d.grid->tree().cbeginValueOn(); it; ++it) {
        maxErr = std::max(maxErr, std::abs(double(*it) - sdf.distance(d.grid->transform().indexToWorld(it.getCoord()))));
        if (acc.isValueOn(it.getCoord())) maxDiff = std::max(maxDiff, std::abs(double(*it - acc.getValue(it.getCoord()))));
    }
    CHECK(maxErr < 1e-5);
    CHECK(maxDiff < 1e-3);
    const double ratio = double(d.grid->activeVoxelCount()) / double(o.grid->activeVoxelCount());
    CHECK(ratio == doctest::Approx(1.0).epsilon(1e-3));
}

TEST_CASE("a vertex too far from the origin for the leaf keys is refused with the limit") {
    TriangleMesh m = boxMesh(Vec3d(0.0), Vec3d(10.0), Vec3d(0.0));
    m.points[0] = Vec3d(9.0e6, 0.0, 0.0);
    MeshBandOptions o;
    o.voxelSize = 1.0;
    bool refused = false;
    try {
        meshToNarrowBand(m, o);
    } catch (const std::exception& e) {
        refused = std::string(e.what()).find("voxels from the origin") != std::string::npos ||
                  std::string(e.what()).find("memory") != std::string::npos;
        MESSAGE(std::string(e.what()));
    }
    CHECK(refused);
}
