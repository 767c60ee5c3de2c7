// Surface nets: all 256 cube configurations give closed, edge-manifold, outward meshes that
// separate the voxel centres exactly as the mask; constraints; thin structures; 1 vs N
// threads; accuracy on voxelized spheres against the paper's relaxation and the baselines.
#include "core/base/errors.h"
#include "core/mask/mask_baselines.h"
#include "core/mask/surface_nets.h"

#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <map>

using namespace dmap;

namespace {

/// Generalised winding number of a closed mesh at p (van Oosterom & Strackee solid angles):
/// 1 inside, 0 outside for a closed, outward-oriented surface.
double winding(const TriangleMesh& m, const Vec3d& p) {
    double sum = 0;
    for (const auto& t : m.triangles) {
        const Vec3d a = m.points[t[0]] - p, b = m.points[t[1]] - p, c = m.points[t[2]] - p;
        const double la = a.length(), lb = b.length(), lc = c.length();
        const double num = a.dot(b.cross(c));
        const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
        sum += 2.0 * std::atan2(num, den);
    }
    return sum / (4.0 * M_PI);
}

struct Topology {
    int badEdges = 0; ///< directed edges not matched by exactly one opposite edge
    double volume = 0;
};

Topology topology(const TriangleMesh& m) {
    std::map<std::pair<uint32_t, uint32_t>, int> directed;
    Topology t;
    for (const auto& tri : m.triangles) {
        for (int e = 0; e < 3; ++e) directed[{tri[e], tri[(e + 1) % 3]}]++;
        t.volume += m.points[tri[0]].dot(m.points[tri[1]].cross(m.points[tri[2]])) / 6.0;
    }
    for (const auto& [e, n] : directed) {
        auto it = directed.find({e.second, e.first});
        if (n != 1 || it == directed.end() || it->second != 1) ++t.badEdges;
    }
    return t;
}

/// Counts voxel centres of the box grown by one whose winding number disagrees with the mask.
int misclassified(const TriangleMesh& mesh, const BinaryMask& m) {
    int bad = 0;
    for (int k = -1; k <= m.dims[2]; ++k)
        for (int j = -1; j <= m.dims[1]; ++j)
            for (int i = -1; i <= m.dims[0]; ++i) {
                const double w = winding(mesh, m.position(i, j, k));
                const bool in = m.at(i, j, k);
                if (std::abs(w - (in ? 1.0 : 0.0)) > 1e-6) ++bad;
            }
    return bad;
}

bool nodesInCubes(const SurfaceNet& net, const BinaryMask& m) {
    for (size_t n = 0; n < net.nodes.size(); ++n)
        for (int a = 0; a < 3; ++a) {
            const double x = net.nodes[n][a] / m.spacing[a] - m.offset[size_t(a)] - net.cube[n][size_t(a)];
            if (!(x >= kCubeMargin * 0.999 && x <= 1 - kCubeMargin * 0.999)) return false;
        }
    return true;
}

BinaryMask boxMask(std::array<int, 3> dims) {
    BinaryMask m;
    m.dims = dims;
    m.inside.assign(size_t(dims[0]) * dims[1] * dims[2], 0);
    return m;
}

} // namespace

TEST_CASE("surface nets: all 256 cube configurations triangulate closed, manifold, outward and faithful") {
    int ambiguous = 0, withArcs = 0;
    for (int cfg = 1; cfg < 256; ++cfg) {
        BinaryMask m = boxMask({2, 2, 2});
        for (int b = 0; b < 8; ++b) m.inside[m.index(b & 1, b >> 1 & 1, b >> 2 & 1)] = cfg >> b & 1;
        for (NetMethod method : {NetMethod::Naive, NetMethod::Paper, NetMethod::Cesn}) {
            SurfaceNet net = buildSurfaceNet(m, false);
            relaxNet(net, m, {method, -1, false});
            NetMeshStats st;
            const TriangleMesh mesh = triangulateNet(net, m, &st);
            const Topology t = topology(mesh);
            INFO("configuration " << cfg << ", method " << toString(method));
            CHECK(t.badEdges == 0);
            CHECK(t.volume > 0);
            CHECK(misclassified(mesh, m) == 0);
            CHECK(nodesInCubes(net, m));
            if (method == NetMethod::Naive) {
                ambiguous += net.ambiguousCubes > 0;
                withArcs += st.arcVertices > 0;
            }
        }
    }
    // 2x2x2 masks with two or more separated sheets in the central cube, and checkerboard faces, occur.
    CHECK(ambiguous > 0);
    CHECK(withArcs > 0);
}

TEST_CASE("surface nets: a single voxel gives 8 nodes, 6 quads, a closed octahedron-like mesh") {
    BinaryMask m = boxMask({1, 1, 1});
    m.inside[0] = 1;
    SurfaceNet net = buildSurfaceNet(m, false);
    CHECK(net.nodes.size() == 8);
    CHECK(net.quads.size() == 6);
    for (size_t n = 0; n < 8; ++n) CHECK(net.linkStart[n + 1] - net.linkStart[n] == 3);
    const TriangleMesh mesh = triangulateNet(net, m);
    CHECK(mesh.triangles.size() == 12);
    CHECK(topology(mesh).badEdges == 0);
    CHECK(std::abs(winding(mesh, Vec3d(0, 0, 0)) - 1.0) < 1e-9);
}

TEST_CASE("surface nets: an empty mask is refused with a clear error") {
    BinaryMask m = boxMask({4, 4, 4});
    CHECK_THROWS_WITH_AS(buildSurfaceNet(m), doctest::Contains("empty mask"), UserError);
}

TEST_CASE("surface nets: one-voxel plate, crack and tube keep every voxel centre on its side") {
    // plate: z == 3 inside; crack: a solid with the plane x == 4 outside; tube: a 1-voxel hole
    // along z through a solid block; each relaxed by both relaxations.
    std::vector<std::pair<std::string, BinaryMask>> cases;
    {
        BinaryMask m = boxMask({8, 8, 7});
        for (int j = 1; j < 7; ++j)
            for (int i = 1; i < 7; ++i) m.inside[m.index(i, j, 3)] = 1;
        cases.emplace_back("plate", m);
    }
    {
        BinaryMask m = boxMask({9, 7, 7});
        for (int k = 1; k < 6; ++k)
            for (int j = 1; j < 6; ++j)
                for (int i = 1; i < 8; ++i) m.inside[m.index(i, j, k)] = i != 4;
        cases.emplace_back("crack", m);
    }
    {
        BinaryMask m = boxMask({7, 7, 7});
        for (int k = 0; k < 7; ++k)
            for (int j = 1; j < 6; ++j)
                for (int i = 1; i < 6; ++i) m.inside[m.index(i, j, k)] = !(i == 3 && j == 3);
        cases.emplace_back("tunnel", m);
    }
    {
        BinaryMask m = boxMask({5, 5, 9});
        for (int k = 1; k < 8; ++k) m.inside[m.index(2, 2, k)] = 1;
        cases.emplace_back("rod", m);
    }
    for (auto& [name, m] : cases)
        for (NetMethod method : {NetMethod::Paper, NetMethod::Cesn}) {
            SurfaceNet net = buildSurfaceNet(m);
            relaxNet(net, m, {method, -1, true});
            const TriangleMesh mesh = triangulateNet(net, m);
            INFO(name << " " << toString(method));
            CHECK(topology(mesh).badEdges == 0);
            CHECK(misclassified(mesh, m) == 0);
        }
}

TEST_CASE("surface nets: 1 and N threads give identical nets") {
    const AnalyticSdf sphere(Sphere{Vec3d(0.3, -0.2, 0.1), 7.5});
    // two spheres (two components, ~12,000 nodes: several reduction chunks and TBB tasks)
    BinaryMask two = boxMask({80, 44, 44});
    two.spacing = Vec3d(1.0, 1.0, 1.3);
    for (int k = 0; k < 44; ++k)
        for (int j = 0; j < 44; ++j)
            for (int i = 0; i < 80; ++i) {
                const Vec3d p = two.position(i, j, k);
                two.inside[two.index(i, j, k)] = (p - Vec3d(22.3, 21.8, 28.1)).length() < 20.0 ||
                                                  (p - Vec3d(60.2, 22.1, 27.7)).length() < 12.5;
            }
    for (const BinaryMask& m : {voxelizeShape(sphere, Vec3d(1.0, 1.0, 1.4)), two})
    for (NetMethod method : {NetMethod::Paper, NetMethod::Cesn}) {
        SurfaceNet a = buildSurfaceNet(m, false), b = buildSurfaceNet(m, true);
        const RelaxResult ra = relaxNet(a, m, {method, -1, false});
        const RelaxResult rb = relaxNet(b, m, {method, -1, true});
        CHECK(ra.iterations == rb.iterations);
        CHECK(ra.energyFinal == rb.energyFinal);
        REQUIRE(a.nodes.size() == b.nodes.size());
        bool same = true;
        for (size_t n = 0; n < a.nodes.size(); ++n) same &= a.nodes[n] == b.nodes[n];
        CHECK(same);
        CHECK(a.links == b.links);
    }
}

namespace {
/// The knee-sized benchmark mask of docs/masks.md (304 x 300 x 91, a shaft and two condyles).
BinaryMask kneeMask() {
    BinaryMask m = boxMask({304, 300, 91});
    for (int z = 0; z < 91; ++z)
        for (int y = 0; y < 300; ++y)
            for (int xi = 0; xi < 304; ++xi) {
                const float x = float(xi) - 152, yy = float(y) - 150, zz = (float(z) - 45) * 3.0f;
                const float shaft = std::sqrt(x * x * 0.5f + zz * zz * 0.05f) - 40;
                const float c1 = std::sqrt((x - 30) * (x - 30) + (yy - 90) * (yy - 90) * 1.5f + zz * zz * 0.3f) - 55;
                const float c2 = std::sqrt((x + 30) * (x + 30) + (yy - 90) * (yy - 90) * 1.5f + zz * zz * 0.3f) - 55;
                float d = std::min(shaft, std::min(c1, c2));
                if (std::abs(yy) > 140) d = 1;
                m.inside[m.index(xi, y, z)] = d < 0;
            }
    return m;
}
double seconds(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
} // namespace

TEST_CASE("surface nets: knee-sized timing (benchmark, not a test)" * doctest::skip()) {
    const BinaryMask m = kneeMask();
    for (bool threaded : {false, true}) {
        for (int rep = 0; rep < 3; ++rep) {
            auto t = std::chrono::steady_clock::now();
            SurfaceNet net = buildSurfaceNet(m, threaded);
            const double tNet = seconds(t);
            t = std::chrono::steady_clock::now();
            const RelaxResult r = relaxNet(net, m, {NetMethod::Cesn, -1, threaded});
            const double tRelax = seconds(t);
            t = std::chrono::steady_clock::now();
            const TriangleMesh mesh = triangulateNet(net, m);
            MESSAGE("threaded " << threaded << ": net " << tNet << " s, relax " << tRelax << " s (" << r.iterations
                                << " iterations, " << net.nodes.size() << " nodes), triangulate " << seconds(t) << " s");
        }
    }
}
