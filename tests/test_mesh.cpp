// Meshes -> narrow bands (core/mesh/mesh_sdf.h), BVH distances and winding numbers
// (core/mesh/mesh_bvh.h), against the analytic shapes of core/analytic/shapes.h.
#include "core/mesh/mesh_bvh.h"
#include "core/mesh/mesh_error.h"
#include "core/mesh/mesh_sdf.h"
#include "core/analytic/shapes.h"
#include "vdbio/mesh_io.h"
#include "mesh_test_util.h"

#include <doctest/doctest.h>
#include <zlib.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <random>

using namespace dmap;
using openvdb::Vec3I;
using dmap::test::append;
using dmap::test::boxMesh;

namespace {

struct Comparison {
    double maxErrVoxels = 0.0; ///< |value - exact| over active voxels
    uint64_t active = 0;
    uint64_t signMismatches = 0; ///< active voxels whose sign differs from exact (|exact| > 1e-6)
    uint64_t missing = 0;        ///< voxels with |exact| < band - 1e-3 voxel that are not active
};

using Exact = std::function<double(const Vec3d&)>;

Comparison compare(const openvdb::FloatGrid& g, const Exact& exact, bool checkMissing = true) {
    Comparison c;
    const double vs = g.voxelSize()[0];
    const double band = g.background();
    for (auto it = g.tree().cbeginValueOn(); it; ++it) {
        const Vec3d p = g.transform().indexToWorld(it.getCoord());
        const double d = exact(p);
        c.maxErrVoxels = std::max(c.maxErrVoxels, std::abs(double(*it) - d) / vs);
        if (std::abs(d) > 1e-6 * vs && ((*it < 0) != (d < 0))) ++c.signMismatches;
        ++c.active;
    }
    if (checkMissing) {
        const openvdb::CoordBBox box = g.evalActiveVoxelBoundingBox().expandBy(2), box2 = box;
        auto acc = g.getConstAccessor();
        for (auto it = box2.begin(); it; ++it) {
            const double d = exact(g.transform().indexToWorld(*it));
            if (std::abs(d) < band - 1e-3 * vs && !acc.isValueOn(*it)) {
                if (++c.missing <= 3) MESSAGE("missing " << *it << " exact " << d << " stored " << acc.getValue(*it));
            }
        }
    }
    return c;
}

MeshBandResult band(const TriangleMesh& m, SignMethod s, double vs = 1.0, double hw = 3.0, bool threaded = true) {
    MeshBandOptions o;
    o.voxelSize = vs;
    o.halfWidth = hw;
    o.sign = s;
    o.threaded = threaded;
    return meshToNarrowBand(m, o);
}

float valueAt(const openvdb::FloatGrid& g, const Vec3d& world) {
    return g.tree().getValue(g.transform().worldToIndexNodeCentered(world));
}

} // namespace

TEST_CASE("Figure 4 polygon cube and tetrahedron match the analytic shapes within 1e-3 voxel") {
    openvdb::initialize();
    const std::string dir = DMAP_SCENES_DIR;
    const AnalyticSdf cube(Box{Vec3d(32.0), Vec3d(30.0), Vec3d(45.0, 45.0, 0.0)});
    const AnalyticSdf tet(Tetrahedron{Vec3d(32.0), 30.0, Vec3d(45.0, 45.0, 0.0)});
    for (const auto& [file, sdf] : {std::pair{dir + "/fig4_polygon_cube.obj", cube}, std::pair{dir + "/fig4_polygon_tetrahedron.obj", tet}}) {
        const TriangleMesh m = readMeshFile(file);
        for (SignMethod s : {SignMethod::Auto, SignMethod::Winding}) {
            CAPTURE(file);
            CAPTURE(toString(s));
            const MeshBandResult r = band(m, s);
            CHECK(std::string(toString(r.signUsed)) == (s == SignMethod::Auto ? "flood" : "winding"));
            const Comparison c = compare(*r.grid, [&](const Vec3d& p) { return sdf.distance(p); });
            CHECK(c.active > 5000);
            CHECK(c.maxErrVoxels < 1e-3);
            CHECK(c.signMismatches == 0);
            CHECK(c.missing == 0);
            // Interior tiles read inside, the far field outside.
            CHECK(valueAt(*r.grid, Vec3d(32.0)) == doctest::Approx(-3.0));
            CHECK(valueAt(*r.grid, Vec3d(32.0, 32.0, 200.0)) == doctest::Approx(3.0));
            CHECK(r.grid->getGridClass() == openvdb::GRID_LEVEL_SET);
        }
    }
}

TEST_CASE("mesh topology counts: closed cube, soup with duplicated vertices, open box, degenerate faces") {
    const TriangleMesh cube = boxMesh(Vec3d(10.0), Vec3d(8.0), Vec3d(0.0));
    MeshBandResult r = band(cube, SignMethod::Auto);
    CHECK(r.topology.vertices == 8);
    CHECK(r.topology.triangles == 12);
    CHECK(r.topology.boundaryEdges == 0);
    CHECK(r.topology.nonmanifoldEdges == 0);
    CHECK(r.topology.components == 1);
    CHECK(std::string(toString(r.signUsed)) == toString(SignMethod::Flood));

    // The same cube as an unwelded soup (36 vertices): welded by position it is closed.
    TriangleMesh soup;
    for (const auto& t : cube.triangles) {
        const uint32_t base = uint32_t(soup.points.size());
        for (int k = 0; k < 3; ++k) soup.points.push_back(cube.points[t[k]]);
        soup.triangles.emplace_back(base, base + 1, base + 2);
    }
    r = band(soup, SignMethod::Auto);
    CHECK(r.topology.vertices == 8);
    CHECK(r.topology.boundaryEdges == 0);
    CHECK(std::string(toString(r.signUsed)) == toString(SignMethod::Flood));
    const AnalyticSdf box(Box{Vec3d(10.0), Vec3d(8.0), Vec3d(0.0)});
    const Comparison c = compare(*r.grid, [&](const Vec3d& p) { return box.distance(p); });
    CHECK(c.maxErrVoxels < 1e-3);
    CHECK(c.signMismatches == 0);

    // Zero-area triangles (a repeated vertex, and three collinear points on an edge).
    TriangleMesh deg = cube;
    deg.triangles.emplace_back(0, 0, 1);
    deg.points.push_back(0.5 * (cube.points[0] + cube.points[1]));
    deg.triangles.emplace_back(0, 8, 1);
    r = band(deg, SignMethod::Auto);
    CHECK(r.topology.degenerateTriangles == 1);
    const Comparison cd = compare(*r.grid, [&](const Vec3d& p) { return box.distance(p); });
    CHECK(cd.maxErrVoxels < 1e-3);
    CHECK(cd.signMismatches == 0);
    CHECK(cd.missing == 0);
}

TEST_CASE("box with one face missing: auto picks the winding sign and the solid stays a box") {
    const TriangleMesh cube = boxMesh(Vec3d(20.3, 20.1, 19.8), Vec3d(24.0), Vec3d(10.0, 20.0, 30.0));
    TriangleMesh open = cube;
    open.triangles.erase(open.triangles.begin() + 2, open.triangles.begin() + 4); // the +x face
    const MeshBandResult r = band(open, SignMethod::Auto);
    CHECK(r.topology.boundaryEdges == 4);
    CHECK(std::string(toString(r.signUsed)) == toString(SignMethod::Winding));
    const AnalyticSdf box(Box{Vec3d(20.3, 20.1, 19.8), Vec3d(24.0), Vec3d(10.0, 20.0, 30.0)});
    // Away from the missing face, band signs agree with the closed box; distances are
    // to the remaining triangles, checked against the BVH.
    const TriangleBvh bvh(open.points, open.triangles);
    const Mat3d R = rotationXYZ(Vec3d(10.0, 20.0, 30.0));
    const Vec3d axis = R * Vec3d(1.0, 0.0, 0.0);
    uint64_t checked = 0, wrong = 0;
    double maxErr = 0.0;
    for (auto it = r.grid->tree().cbeginValueOn(); it; ++it) {
        const Vec3d p = r.grid->transform().indexToWorld(it.getCoord());
        maxErr = std::max(maxErr, std::abs(std::abs(double(*it)) - bvh.distance(p)));
        if ((p - Vec3d(20.3, 20.1, 19.8)).dot(axis) > 12.0 - 4.0) continue; // near the hole
        ++checked;
        wrong += ((*it < 0) != (box.distance(p) < 0)) ? 1 : 0;
    }
    CHECK(checked > 10000);
    CHECK(wrong == 0);
    CHECK(maxErr < 1e-3);
    CHECK(valueAt(*r.grid, Vec3d(20.3, 20.1, 19.8)) < 0.0f);    // centre inside
    CHECK(valueAt(*r.grid, Vec3d(20.3, 20.1, 19.8) + 6.0 * axis) < 0.0f); // towards the hole, still inside
    CHECK(valueAt(*r.grid, Vec3d(20.3, 20.1, 19.8) + 30.0 * axis) > 0.0f); // beyond it, outside
}

TEST_CASE("two nested shells: flood fills both; winding keeps an inverted inner shell as a cavity") {
    const TriangleMesh outer = boxMesh(Vec3d(30.0), Vec3d(40.0), Vec3d(0.0, 30.0, 0.0));
    const TriangleMesh inner = boxMesh(Vec3d(30.0), Vec3d(16.0), Vec3d(0.0, 30.0, 0.0));
    TriangleMesh both = outer;
    append(both, inner);
    MeshBandResult r = band(both, SignMethod::Auto);
    CHECK(r.topology.components == 2);
    CHECK(std::string(toString(r.signUsed)) == toString(SignMethod::Flood));
    CHECK(valueAt(*r.grid, Vec3d(30.0)) < 0.0f);
    CHECK(valueAt(*r.grid, Vec3d(30.0, 30.0, 43.0)) < 0.0f); // between the shells
    r = band(both, SignMethod::Winding); // w = 2 inside the inner shell
    CHECK(valueAt(*r.grid, Vec3d(30.0)) < 0.0f);
    CHECK(valueAt(*r.grid, Vec3d(30.0, 30.0, 43.0)) < 0.0f);

    TriangleMesh cavity = outer;
    append(cavity, inner, /*flip=*/true);
    r = band(cavity, SignMethod::Winding);
    const AnalyticSdf a(Box{Vec3d(30.0), Vec3d(40.0), Vec3d(0.0, 30.0, 0.0)});
    const AnalyticSdf b(Box{Vec3d(30.0), Vec3d(16.0), Vec3d(0.0, 30.0, 0.0)});
    const Comparison c = compare(*r.grid, [&](const Vec3d& p) { return std::max(a.distance(p), -b.distance(p)); });
    CHECK(c.maxErrVoxels < 1e-3);
    CHECK(c.signMismatches == 0);
    CHECK(c.missing == 0);
    CHECK(valueAt(*r.grid, Vec3d(30.0)) > 0.0f); // the cavity is outside
    CHECK(r.topology.flippedTriangles == 0);     // each shell was consistent as given
}

TEST_CASE("a plate 0.5 voxel thick keeps exact distances and the right sign") {
    const Vec3d centre(16.2, 15.9, 10.0), size(20.0, 14.0, 0.5);
    const TriangleMesh plate = boxMesh(centre, size, Vec3d(0.0));
    const AnalyticSdf sdf(Box{centre, size, Vec3d(0.0)});
    for (SignMethod s : {SignMethod::Flood, SignMethod::Winding}) {
        CAPTURE(toString(s));
        const MeshBandResult r = band(plate, s);
        const Comparison c = compare(*r.grid, [&](const Vec3d& p) { return sdf.distance(p); });
        CHECK(c.maxErrVoxels < 1e-3);
        CHECK(c.signMismatches == 0);
        CHECK(c.missing == 0);
        CHECK(valueAt(*r.grid, Vec3d(16.0, 16.0, 10.0)) < 0.0f); // the one voxel layer inside
    }
}

TEST_CASE("flipped and duplicated faces, self-intersecting shells: winding gives the sensible solid") {
    const Vec3d centre(20.0, 21.0, 19.5);
    const TriangleMesh cube = boxMesh(centre, Vec3d(20.0), Vec3d(0.0, 0.0, 25.0));
    const AnalyticSdf box(Box{centre, Vec3d(20.0), Vec3d(0.0, 0.0, 25.0)});
    auto exact = [&](const Vec3d& p) { return box.distance(p); };

    TriangleMesh flipped = cube;
    std::swap(flipped.triangles[4][1], flipped.triangles[4][2]);
    std::swap(flipped.triangles[5][1], flipped.triangles[5][2]);
    MeshBandResult r = band(flipped, SignMethod::Winding);
    CHECK(r.topology.inconsistentEdges > 0);
    CHECK(r.topology.flippedTriangles == 2);
    Comparison c = compare(*r.grid, exact);
    CHECK(c.maxErrVoxels < 1e-3);
    CHECK(c.signMismatches == 0);

    TriangleMesh dup = cube; // one face listed twice, the copy reversed
    dup.triangles.emplace_back(cube.triangles[0][0], cube.triangles[0][2], cube.triangles[0][1]);
    dup.triangles.emplace_back(cube.triangles[1][0], cube.triangles[1][2], cube.triangles[1][1]);
    r = band(dup, SignMethod::Auto);
    CHECK(r.topology.nonmanifoldEdges > 0);
    CHECK(std::string(toString(r.signUsed)) == toString(SignMethod::Winding));
    CHECK(r.topology.duplicateTriangles == 2);
    c = compare(*r.grid, exact);
    CHECK(c.maxErrVoxels < 1e-3);
    CHECK(c.signMismatches == 0);
    CHECK(c.missing == 0);

    // Two overlapping cubes (self-intersecting union): signs follow the union.
    const TriangleMesh second = boxMesh(centre + Vec3d(9.0, 4.0, 3.0), Vec3d(20.0), Vec3d(0.0));
    const AnalyticSdf box2(Box{centre + Vec3d(9.0, 4.0, 3.0), Vec3d(20.0), Vec3d(0.0)});
    TriangleMesh uni = cube;
    append(uni, second);
    for (SignMethod s : {SignMethod::Flood, SignMethod::Winding}) {
        CAPTURE(toString(s));
        r = band(uni, s);
        uint64_t wrong = 0, n = 0;
        for (auto it = r.grid->tree().cbeginValueOn(); it; ++it) {
            const Vec3d p = r.grid->transform().indexToWorld(it.getCoord());
            const double d = std::min(box.distance(p), box2.distance(p));
            if (std::abs(d) < 1e-6 || std::abs(*it) < 1e-6f) continue; // on a triangle: no sign
            ++n;
            if ((*it < 0) != (d < 0)) ++wrong;
        }
        CHECK(n > 10000);
        MESSAGE(std::string(toString(s)) << ": " << wrong << " of " << n << " band voxels with the wrong sign");
        // Both give the union exactly (meshToVolume's exterior flood, the former flood
        // engine, erred on 22 of 20326 voxels at the surface here).
        CHECK(wrong == 0);
    }
}

TEST_CASE("a mesh 1e5 units from the origin keeps 1e-3 voxel accuracy") {
    const Vec3d centre(1.0e5 + 0.3, 1.0e5 - 0.2, -1.0e5 + 0.1);
    const TriangleMesh cube = boxMesh(centre, Vec3d(30.0), Vec3d(45.0, 45.0, 0.0));
    const AnalyticSdf box(Box{centre, Vec3d(30.0), Vec3d(45.0, 45.0, 0.0)});
    for (SignMethod s : {SignMethod::Flood, SignMethod::Winding}) {
        const MeshBandResult r = band(cube, s);
        const Comparison c = compare(*r.grid, [&](const Vec3d& p) { return box.distance(p); });
        CHECK(c.active > 10000);
        CHECK(c.maxErrVoxels < 1e-3);
        CHECK(c.signMismatches == 0);
        CHECK(c.missing == 0);
    }
}

TEST_CASE("serial and threaded conversions give identical grids") {
    const TriangleMesh m = readMeshFile(std::string(DMAP_SCENES_DIR) + "/fig4_polygon_tetrahedron.obj");
    for (SignMethod s : {SignMethod::Flood, SignMethod::Winding, SignMethod::Unsigned}) {
        const MeshBandResult a = band(m, s, 0.7, 3.0, false), b = band(m, s, 0.7, 3.0, true);
        CHECK(a.grid->tree().hasSameTopology(b.grid->tree()));
        uint64_t diff = 0;
        auto acc = b.grid->getConstAccessor();
        for (auto it = a.grid->tree().cbeginValueAll(); it; ++it)
            if (acc.getValue(it.getCoord()) != *it) ++diff;
        CHECK(diff == 0);
    }
}

TEST_CASE("unsigned distance: no negative values, exact magnitudes") {
    const TriangleMesh m = boxMesh(Vec3d(12.0), Vec3d(10.0), Vec3d(30.0, 0.0, 0.0));
    const AnalyticSdf box(Box{Vec3d(12.0), Vec3d(10.0), Vec3d(30.0, 0.0, 0.0)});
    const MeshBandResult r = band(m, SignMethod::Unsigned);
    CHECK(std::string(toString(r.signUsed)) == toString(SignMethod::Unsigned));
    double maxErr = 0.0;
    for (auto it = r.grid->tree().cbeginValueAll(); it; ++it) CHECK(*it >= 0.0f);
    for (auto it = r.grid->tree().cbeginValueOn(); it; ++it)
        maxErr = std::max(maxErr, std::abs(*it - std::abs(box.distance(r.grid->transform().indexToWorld(it.getCoord())))));
    CHECK(maxErr < 1e-3);
}

TEST_CASE("BVH distance and fast winding number against brute force") {
    // A bumpy closed sphere (subdivided octahedron), 8192 triangles.
    TriangleMesh m;
    m.points = {Vec3d(1, 0, 0), Vec3d(-1, 0, 0), Vec3d(0, 1, 0), Vec3d(0, -1, 0), Vec3d(0, 0, 1), Vec3d(0, 0, -1)};
    m.triangles = {Vec3I(0, 2, 4), Vec3I(2, 1, 4), Vec3I(1, 3, 4), Vec3I(3, 0, 4),
                   Vec3I(2, 0, 5), Vec3I(1, 2, 5), Vec3I(3, 1, 5), Vec3I(0, 3, 5)};
    for (int level = 0; level < 5; ++level) {
        std::vector<Vec3I> next;
        for (const auto& t : m.triangles) {
            uint32_t mid[3];
            for (int k = 0; k < 3; ++k) {
                Vec3d p = 0.5 * (m.points[t[k]] + m.points[t[(k + 1) % 3]]);
                p.normalize();
                mid[k] = uint32_t(m.points.size());
                m.points.push_back(p); // unwelded midpoints: fine for a soup
            }
            next.emplace_back(t[0], mid[0], mid[2]);
            next.emplace_back(mid[0], t[1], mid[1]);
            next.emplace_back(mid[2], mid[1], t[2]);
            next.emplace_back(mid[0], mid[1], mid[2]);
        }
        m.triangles = next;
    }
    for (auto& p : m.points) p *= 10.0 * (1.0 + 0.05 * std::sin(5.0 * p[0]) * std::cos(3.0 * p[1]));
    REQUIRE(m.triangles.size() == 8192);
    const TriangleBvh bvh(m.points, m.triangles);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-14.0, 14.0);
    double maxDist = 0.0, maxFast = 0.0, maxRef = 0.0;
    int inside = 0;
    for (int i = 0; i < 300; ++i) {
        const Vec3d q(u(rng), u(rng), u(rng));
        double brute = std::numeric_limits<double>::max();
        for (const auto& t : m.triangles) brute = std::min(brute, pointTriangleDistance(q, m.points[t[0]], m.points[t[1]], m.points[t[2]]));
        maxDist = std::max(maxDist, std::abs(bvh.distance(q) - brute));
        const double w = bvh.windingNumberExact(q);
        CHECK(std::abs(w - std::round(w)) < 1e-9); // closed: an integer
        inside += w > 0.5 ? 1 : 0;
        if (brute > 0.05) maxFast = std::max(maxFast, std::abs(bvh.windingNumber(q) - w));
        maxRef = std::max(maxRef, std::abs(bvh.windingNumber(q, kReferenceBeta) - w));
    }
    CHECK(maxDist == 0.0);
    CHECK(inside > 30);
    // Measured: 0.058 (beta 2) and 0.014 (beta 4); the inside test needs errors well below 1/2.
    CHECK(maxFast < 0.1);
    CHECK(maxRef < 0.03);
    MESSAGE("fast winding max error " << maxFast << ", reference (beta 4) " << maxRef);
}

TEST_CASE("error block: the Figure 4 cube measured against the independent BVH") {
    const TriangleMesh m = readMeshFile(std::string(DMAP_SCENES_DIR) + "/fig4_polygon_cube.obj");
    const MeshBandResult r = band(m, SignMethod::Auto);
    const MeshErrorStats e = measureMeshBandError(*r.grid, m, true);
    CHECK(e.samples >= 10000);
    CHECK(e.maxAbsVoxels < 1e-3);
    CHECK(e.signAgreement == doctest::Approx(1.0));
    CHECK(e.signReference == "exact");
    // A grid with a deliberate error shows up in the block.
    openvdb::FloatGrid::Ptr bad = r.grid->deepCopy();
    for (auto it = bad->tree().beginValueOn(); it; ++it) it.setValue(-*it);
    const MeshErrorStats eb = measureMeshBandError(*bad, m, true);
    CHECK(eb.signAgreement < 0.1);
}

TEST_CASE("mesh files: every format and its .gz variant reads the same triangles") {
    const TriangleMesh cube = boxMesh(Vec3d(1.5, 2.5, 3.5), Vec3d(2.0, 3.0, 4.0), Vec3d(0.0));
    const std::filesystem::path dir = std::filesystem::temp_directory_path() / "dmap_test_mesh_io";
    std::filesystem::create_directories(dir);
    const std::vector<std::pair<std::string, bool>> cases = {{"a.obj", false}, {"a.off", false}, {"a.ply", false},
                                                             {"b.ply", true},  {"a.stl", false}, {"b.stl", true},
                                                             {"a.om", true}};
    for (const auto& [name, binary] : cases) {
        CAPTURE(name);
        const auto path = dir / name;
        writeMeshFile(path, cube, binary);
        MeshFileInfo info;
        TriangleMesh back = readMeshFile(path, &info);
        CHECK(back.triangles.size() == 12);
        const BBoxd bb = meshBounds(back);
        CHECK(bb.min()[0] == doctest::Approx(0.5));
        CHECK(bb.max()[2] == doctest::Approx(5.5));
        // gzip it and read again
        std::string data;
        {
            std::ifstream is(path, std::ios::binary);
            data.assign(std::istreambuf_iterator<char>(is), {});
        }
        const auto gz = dir / (name + ".gz");
        gzFile f = gzopen(gz.c_str(), "wb");
        gzwrite(f, data.data(), unsigned(data.size()));
        gzclose(f);
        back = readMeshFile(gz, &info);
        CHECK(info.compressed);
        CHECK(back.triangles.size() == 12);
        const MeshBandResult r = band(back, SignMethod::Auto, 0.25);
        CHECK(r.topology.boundaryEdges == 0);
        CHECK(r.topology.vertices == 8);
    }
    std::filesystem::remove_all(dir);
}

namespace {

/// A UV sphere (radius r, outward triangles) with the triangles whose centroid lies
/// within capDeg of any of `holes` removed: an open scan with round holes.
TriangleMesh holedSphere(const Vec3d& c, double r, int nu, int nv, const std::vector<Vec3d>& holes, double capDeg) {
    TriangleMesh m;
    for (int j = 0; j <= nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const double th = M_PI * j / nv, ph = 2 * M_PI * i / nu;
            m.points.push_back(c + r * Vec3d(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)));
        }
    auto at = [&](int i, int j) { return unsigned(j * nu + (i % nu)); };
    const double cosCap = std::cos(capDeg * M_PI / 180.0);
    auto keep = [&](const Vec3I& t) {
        Vec3d d = (m.points[t[0]] + m.points[t[1]] + m.points[t[2]]) / 3.0 - c;
        d.normalize();
        for (Vec3d h : holes)
            if (d.dot(h.unit()) > cosCap) return false;
        return true;
    };
    for (int j = 0; j < nv; ++j)
        for (int i = 0; i < nu; ++i) {
            const Vec3I a(at(i, j), at(i + 1, j + 1), at(i + 1, j)), b(at(i, j), at(i, j + 1), at(i + 1, j + 1));
            for (const Vec3I& t : {a, b})
                if (t[0] != t[1] && t[1] != t[2] && t[0] != t[2] && keep(t)) m.triangles.push_back(t);
        }
    return m;
}

} // namespace

namespace {

struct SignCheck {
    uint64_t clear = 0, wrong = 0, wrongTiles = 0;
};

/// At `count` random voxel centres of the box [lo, hi] (world units) where the exact
/// solid-angle winding number is clear-cut (|w - 1/2| > 0.2), how many of the grid's
/// values (active or in a tile) have the wrong sign (w > 1/2 is inside).
SignCheck clearCutSigns(const openvdb::FloatGrid& grid, const TriangleMesh& m, double lo, double hi, int count, unsigned seed) {
    const TriangleBvh bvh(m.points, m.triangles);
    auto acc = grid.getConstAccessor();
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(lo, hi);
    SignCheck sc;
    for (int n = 0; n < count; ++n) {
        const openvdb::Coord ijk = grid.transform().worldToIndexNodeCentered(Vec3d(u(rng), u(rng), u(rng)));
        const Vec3d p = grid.transform().indexToWorld(ijk);
        const double w = bvh.windingNumberExact(p);
        if (std::abs(w - 0.5) <= 0.2) continue;
        ++sc.clear;
        const bool in = acc.getValue(ijk) < 0;
        if (in != (w > 0.5)) {
            ++sc.wrong;
            sc.wrongTiles += !acc.isValueOn(ijk);
            if (sc.wrong <= 5)
                MESSAGE("wrong at " << p << ": w " << w << ", value " << acc.getValue(ijk) << (acc.isValueOn(ijk) ? " (band)" : " (tile)"));
        }
    }
    return sc;
}

/// The mesh with each triangle dropped with probability `fraction` (a scan full of
/// small holes and open pieces).
TriangleMesh dropTriangles(const TriangleMesh& m, double fraction, unsigned seed) {
    TriangleMesh out;
    out.points = m.points;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (const auto& t : m.triangles)
        if (u(rng) >= fraction) out.triangles.push_back(t);
    return out;
}

} // namespace

TEST_CASE("open scans: winding signs of band voxels and tiles agree with the exact winding number") {
    // Holes cut into a closed sphere: at clear-cut points (|w - 1/2| > 0.2 by the exact
    // solid-angle sum) every voxel centre of the grid's box, active or in a tile, has the
    // sign of w > 1/2 (issue 18: >= 99.9 %).
    const Vec3d c(40.3, 39.7, 40.1);
    std::vector<Vec3d> holes = {Vec3d(1, 0.2, 0), Vec3d(-0.3, 1, 0.4), Vec3d(0, -0.5, -1), Vec3d(-1, -1, 1)};
    struct Case { std::vector<Vec3d> holes; double cap; double drop = 0.0; };
    std::vector<Case> cases = {{holes, 28.0}, {holes, 45.0}, {{Vec3d(0, 1, 0)}, 80.0}};
    // Many open pieces: 26 holes on a lattice of directions, 20 degrees each.
    std::vector<Vec3d> many;
    for (int x = -1; x <= 1; ++x)
        for (int y = -1; y <= 1; ++y)
            for (int z = -1; z <= 1; ++z)
                if (x || y || z) many.push_back(Vec3d(x, y, z));
    cases.push_back({many, 20.0});
    cases.push_back({many, 24.0});
    cases.push_back({holes, 27.0}); // with 3 % of the triangles flipped, below
    cases.push_back({{}, 0.0, 0.12}); // a sieve: 12 % of the triangles dropped at random
    for (const Case& cs : cases) {
        CAPTURE(cs.cap);
        CAPTURE(cs.holes.size());
        CAPTURE(cs.drop);
        TriangleMesh m = holedSphere(c, 32.0, 96, 48, cs.holes, cs.cap);
        if (cs.drop > 0) m = dropTriangles(m, cs.drop, 3);
        if (cs.cap == 27.0)
            for (size_t t = 0; t < m.triangles.size(); t += 33) std::swap(m.triangles[t][1], m.triangles[t][2]);
        const MeshBandResult r = band(m, SignMethod::Winding, 0.625);
        REQUIRE(r.topology.boundaryEdges > 50);
        CHECK(r.topology.rimBlocks > 0);
        const SignCheck sc = clearCutSigns(*r.grid, m, -2.0, 82.0, 6000, 7);
        CHECK(sc.clear > 3000);
        CHECK_MESSAGE(double(sc.wrong) <= 0.001 * double(sc.clear), sc.wrong << " of " << sc.clear << " wrong (" << sc.wrongTiles << " in tiles)");
    }
}

TEST_CASE("open scans: the bunny with 12 % of its triangles dropped, at 128 voxels across") {
    // The scan: a real shape full of small holes (1,100+ boundary edges). Before
    // the rim blocks, 37 of 5,981 clear-cut points had the wrong sign (20 in leaves'
    // inactive voxels, 17 band voxels inheriting a sign across a hole) and the report's
    // sign_agreement was 0.968.
    const TriangleMesh bunny = readMeshFile(std::string(DMAP_SCENES_DIR) + "/bunny.ply");
    BBoxd bb;
    for (const auto& p : bunny.points) bb.expand(p);
    const Vec3d ext = bb.max() - bb.min();
    const double vs = std::max(ext[0], std::max(ext[1], ext[2])) / 128.0;
    // Half-width 1: too narrow for the rim blocks' even-neighbour shortcut, so every
    // voxel of a rim block gets its own winding number.
    for (const auto& [flip, hw] : std::vector<std::pair<bool, double>>{{false, 3.0}, {true, 3.0}, {false, 1.0}}) {
        CAPTURE(flip);
        CAPTURE(hw);
        TriangleMesh m = dropTriangles(bunny, 0.12, 1);
        if (flip)
            for (size_t t = 0; t < m.triangles.size(); t += 33) std::swap(m.triangles[t][1], m.triangles[t][2]);
        const MeshBandResult r = band(m, SignMethod::Winding, vs, hw);
        REQUIRE(r.topology.boundaryEdges > 1000);
        const double lo = std::min(bb.min()[0], std::min(bb.min()[1], bb.min()[2])) - 4 * vs;
        const double hi = std::max(bb.max()[0], std::max(bb.max()[1], bb.max()[2])) + 4 * vs;
        const SignCheck sc = clearCutSigns(*r.grid, m, lo, hi, 6000, 11);
        CHECK(sc.clear > 3000);
        CHECK_MESSAGE(double(sc.wrong) <= 0.001 * double(sc.clear), sc.wrong << " of " << sc.clear << " wrong (" << sc.wrongTiles << " in tiles)");
        const MeshErrorStats e = measureMeshBandError(*r.grid, m, true, true, r.signTriangles);
        CHECK(e.signAgreement >= 0.999);
        CHECK(flip == !r.signTriangles.empty());
        if (flip) CHECK(e.signAgreementAsGiven >= 0.0);
    }
}
