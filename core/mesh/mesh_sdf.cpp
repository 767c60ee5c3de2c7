// mesh_sdf.cpp: triangle meshes -> narrow bands; the only translation unit that
// instantiates OpenVDB's mesh-to-volume.
//
// Pipeline: validate -> topology (welded by exact position) -> memory check ->
// distance -> sign.
// - Distance, engine Dmap (default): core/mesh/mesh_band.h, exact point-triangle distances
//   for every band voxel by culled brute force per leaf. Engine OpenVdb (comparison):
//   tools::meshToVolume, then one repair pass that makes its propagated distances exact.
// - Sign: Flood = (Dmap) signed ray-crossing counts along z lattice lines, inside where
//   the count is non-zero, beyond the band a signed flood fill; (OpenVdb) meshToVolume's
//   own exterior flood fill. Winding = unsigned band, then every band voxel negative
//   where the fast winding number exceeds 1/2, the inactive voxels of band leaves by a
//   scanline fill from their leaf's band voxels, and every other 8^3 block inside the
//   mesh's bounding box classified by the winding number at its centre (per voxel where
//   the centre value is ambiguous), so an inside/outside query is right anywhere, holes
//   included.
#include "core/mesh/mesh_sdf.h"

#include "core/base/errors.h"
#include "core/base/huge_pages.h"
#include "core/mesh/mesh_band.h"
#include "core/mesh/mesh_bvh.h"
#include "core/levelset/narrowband.h"

#include <openvdb/math/Proximity.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetRebuild.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <map>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

namespace dmap {
namespace {

using openvdb::Coord;
using openvdb::Vec3I;
using LeafT = openvdb::FloatTree::LeafNodeType;
using Node1T = openvdb::FloatTree::RootNodeType::ChildNodeType::ChildNodeType; // 128^3
constexpr int kLeafDim = int(LeafT::DIM);   // 8
constexpr int kNode1Dim = int(Node1T::DIM); // 128

/// A block whose centre winding number is within this of 1/2 is classified voxel by
/// voxel (or block by block) instead of as a whole. Away from the surface w is
/// harmonic; it only changes quickly near the rim of a hole, where 0.25 leaves room
/// for w to vary by a quarter across the block before a voxel could be misclassified.
constexpr double kBlockAmbiguity = 0.25;
/// Inside test threshold of the generalized winding number.
constexpr double kInsideWinding = 0.5;
/// Band voxels nearer the surface than this (voxels) get their own winding number;
/// the rest inherit the sign (propagateSigns). Half a voxel keeps every link test
/// between two inherited voxels strict (|a| + |b| > 1 voxel).
constexpr double kWindingNearVoxels = 0.5;
/// Rim blocks (RimBlocks) reach this far beyond the half-width from a rim edge.
constexpr double kRimExtraVoxels = 2.0;
/// A rim block's voxel off the band takes its even neighbour's sign when that
/// neighbour's winding number is this far from 1/2 (rimBlockInside).
constexpr double kRimCoarseMargin = 0.2;
/// Sign propagation passes: the band is at most 2 * halfWidth voxels deep, and the
/// direct evaluation catches whatever is left.
constexpr int kMaxSignPasses = 8;
/// Repair passes over the band (see repairBandDistances); each pass lets a closer
/// triangle travel one voxel; one pass fixed every error the tests measure.
constexpr int kRepairPasses = 1;
/// meshToVolume's voxelization computes distances to every triangle near a voxel,
/// so voxels this close to the surface (voxels) are already exact and skip repair.
constexpr double kExactCoreVoxels = 1.5;
/// A candidate replaces the stored distance only when closer by more than this
/// (voxels): ~1e3 double ulps at 1e5 voxels from the origin, far below float storage.
constexpr double kRepairTolerance = 1e-9;

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

struct IndexSpaceMesh {
    const std::vector<openvdb::Vec3d>* points; // index space (world / voxel size)
    const std::vector<Vec3I>* triangles;
    size_t polygonCount() const { return triangles->size(); }
    size_t pointCount() const { return points->size(); }
    size_t vertexCount(size_t) const { return 3; }
    void getIndexSpacePoint(size_t n, size_t v, openvdb::Vec3d& pos) const { pos = (*points)[(*triangles)[n][v]]; }
};

void validateMesh(const TriangleMesh& m) {
    if (m.triangles.empty()) throw UserError("the mesh has no faces (0 triangles); a surface needs at least one triangle");
    for (size_t i = 0; i < m.points.size(); ++i) {
        const auto& p = m.points[i];
        if (!(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]))) {
            std::ostringstream s;
            s << "vertex " << i << " has a non-finite coordinate (" << p[0] << ", " << p[1] << ", " << p[2]
              << "); every coordinate must be a finite number";
            throw UserError(s.str());
        }
    }
    const size_t n = m.points.size();
    for (size_t i = 0; i < m.triangles.size(); ++i)
        for (int k = 0; k < 3; ++k)
            if (m.triangles[i][k] >= n) {
                std::ostringstream s;
                s << "triangle " << i << " refers to vertex " << m.triangles[i][k] << ", but the mesh has "
                  << n << " vertices (valid indices 0.." << (n == 0 ? 0 : n - 1) << ")";
                throw UserError(s.str());
            }
}

/// Welded vertex ids: vertices at exactly the same position share one id.
std::vector<uint32_t> weldVertices(const std::vector<openvdb::Vec3d>& pts) {
    HugeVector<uint32_t> order(pts.size());
    std::iota(order.begin(), order.end(), 0u);
    auto less = [&](uint32_t a, uint32_t b) {
        const auto &p = pts[a], &q = pts[b];
        if (p[0] != q[0]) return p[0] < q[0];
        if (p[1] != q[1]) return p[1] < q[1];
        if (p[2] != q[2]) return p[2] < q[2];
        return a < b;
    };
    tbb::parallel_sort(order.begin(), order.end(), less);
    std::vector<uint32_t> id(pts.size());
    for (size_t i = 0; i < order.size(); ++i) {
        if (i > 0 && pts[order[i]] == pts[order[i - 1]]) id[order[i]] = id[order[i - 1]];
        else id[order[i]] = order[i];
    }
    return id;
}

struct Edge {
    uint32_t lo, hi, tri;
    bool forward; // the triangle traverses lo -> hi
    bool operator<(const Edge& e) const {
        if (lo != e.lo) return lo < e.lo;
        if (hi != e.hi) return hi < e.hi;
        return tri < e.tri;
    }
};

struct Analysis {
    MeshTopology topology;
    std::vector<Vec3I> welded; // triangles in welded ids (all of them, input order)
};

uint32_t findRoot(std::vector<uint32_t>& parent, uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
}

HugeVector<Edge> edgesOf(const std::vector<Vec3I>& tris, const std::vector<char>& use) {
    HugeVector<Edge> edges;
    edges.reserve(tris.size() * 3);
    for (size_t t = 0; t < tris.size(); ++t) {
        if (!use[t]) continue;
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = tris[t][k], b = tris[t][(k + 1) % 3];
            edges.push_back(Edge{std::min(a, b), std::max(a, b), uint32_t(t), a < b});
        }
    }
    tbb::parallel_sort(edges.begin(), edges.end());
    return edges;
}

bool isDegenerate(const Vec3I& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; }

Analysis analyse(const TriangleMesh& m) {
    Analysis a;
    const std::vector<uint32_t> id = weldVertices(m.points);
    a.welded.resize(m.triangles.size());
    std::vector<char> used(m.points.size(), 0), use(m.triangles.size(), 0);
    for (size_t t = 0; t < m.triangles.size(); ++t) {
        const auto& tr = m.triangles[t];
        a.welded[t] = Vec3I(id[tr[0]], id[tr[1]], id[tr[2]]);
        for (int k = 0; k < 3; ++k) used[a.welded[t][k]] = 1;
        use[t] = !isDegenerate(a.welded[t]);
        if (!use[t]) ++a.topology.degenerateTriangles;
    }
    MeshTopology& top = a.topology;
    top.triangles = m.triangles.size();
    for (size_t i = 0; i < used.size(); ++i) top.vertices += used[i] ? 1 : 0;
    const HugeVector<Edge> edges = edgesOf(a.welded, use);
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
        const size_t uses = j - i;
        if (uses == 1) ++top.boundaryEdges;
        else if (uses > 2) ++top.nonmanifoldEdges;
        else if (edges[i].forward == edges[i + 1].forward) ++top.inconsistentEdges;
        i = j;
    }
    // Connected components: triangles sharing a (welded) vertex.
    std::vector<uint32_t> parent(m.points.size());
    std::iota(parent.begin(), parent.end(), 0u);
    for (const auto& t : a.welded) {
        const uint32_t r0 = findRoot(parent, t[0]);
        for (int k = 1; k < 3; ++k) {
            const uint32_t r = findRoot(parent, t[k]);
            if (r != r0) parent[r] = r0;
        }
    }
    for (size_t v = 0; v < parent.size(); ++v)
        if (used[v] && findRoot(parent, uint32_t(v)) == v) ++top.components;
    return a;
}

/// Triangles for the winding number: degenerate and duplicate triangles removed
/// (a duplicate listed with opposite orientation would cancel its twin), and each
/// edge-connected manifold patch oriented consistently, keeping the orientation the
/// majority of its triangles had (so one flipped face is repaired, while a shell
/// that is inverted as a whole - a cavity - stays a cavity).
std::vector<Vec3I> windingTriangles(const Analysis& a, uint64_t* flipped, uint64_t* duplicates) {
    const auto& W = a.welded;
    std::vector<uint32_t> keys;
    keys.reserve(W.size());
    for (uint32_t t = 0; t < W.size(); ++t)
        if (!isDegenerate(W[t])) keys.push_back(t);
    auto sorted = [&](uint32_t t) {
        std::array<uint32_t, 3> k{W[t][0], W[t][1], W[t][2]};
        std::sort(k.begin(), k.end());
        return k;
    };
    tbb::parallel_sort(keys.begin(), keys.end(), [&](uint32_t x, uint32_t y) {
        const auto kx = sorted(x), ky = sorted(y);
        return kx != ky ? kx < ky : x < y;
    });
    std::vector<char> use(W.size(), 0);
    for (size_t i = 0; i < keys.size(); ++i) {
        if (i > 0 && sorted(keys[i]) == sorted(keys[i - 1])) {
            ++*duplicates;
            continue;
        }
        use[keys[i]] = 1;
    }
    const HugeVector<Edge> edges = edgesOf(W, use);
    // Adjacency across manifold edges: (neighbour, same traversal direction).
    std::vector<std::vector<std::pair<uint32_t, bool>>> adj(W.size());
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
        if (j - i == 2) {
            const bool same = edges[i].forward == edges[i + 1].forward;
            adj[edges[i].tri].emplace_back(edges[i + 1].tri, same);
            adj[edges[i + 1].tri].emplace_back(edges[i].tri, same);
        }
        i = j;
    }
    std::vector<signed char> flip(W.size(), -1);
    std::vector<uint32_t> patch, queue;
    for (uint32_t s = 0; s < W.size(); ++s) {
        if (!use[s] || flip[s] >= 0) continue;
        patch.clear();
        queue.assign(1, s);
        flip[s] = 0;
        for (size_t q = 0; q < queue.size(); ++q) {
            const uint32_t t = queue[q];
            patch.push_back(t);
            for (const auto& [nb, same] : adj[t]) {
                if (flip[nb] >= 0) continue;
                flip[nb] = static_cast<signed char>(flip[t] ^ (same ? 1 : 0));
                queue.push_back(nb);
            }
        }
        size_t nflip = 0;
        for (uint32_t t : patch) nflip += size_t(flip[t]);
        if (2 * nflip > patch.size()) {
            for (uint32_t t : patch) flip[t] = static_cast<signed char>(1 - flip[t]);
            nflip = patch.size() - nflip;
        }
        *flipped += nflip;
    }
    std::vector<Vec3I> out;
    out.reserve(keys.size());
    for (uint32_t t = 0; t < W.size(); ++t) {
        if (!use[t]) continue;
        out.push_back(flip[t] ? Vec3I(W[t][0], W[t][2], W[t][1]) : W[t]);
    }
    return out;
}

using BandLeaves = openvdb::tree::LeafManager<openvdb::FloatTree>;
/// Per band leaf and voxel: 1 once the voxel's sign is known, else 0.
using KnownSigns = std::vector<std::array<signed char, LeafT::NUM_VOXELS>>;

Vec3d worldOf(const Coord& c, double vs) { return Vec3d(c.x() * vs, c.y() * vs, c.z() * vs); }

/// Where the winding number can pass 1/2 away from the triangles: near the rims of
/// holes (boundary edges), non-manifold edges and edges whose two triangles disagree
/// in orientation. There w winds around the edge (|grad w| ~ 1 / (2 pi rho) at
/// distance rho) and the surface that spans a hole, w = 1/2, meets the band within a
/// half-width of the rim, so neither a sign inherited from a neighbour nor a block's
/// centre value can be trusted. Rim blocks: the 8^3 blocks within kRimVoxels of such an
/// edge (a closed, consistently oriented mesh has none); their voxels each get their
/// own winding number.
struct RimBlocks {
    std::vector<Coord> blocks; ///< sorted 8^3 block origins
    std::vector<Coord> nodes;  ///< sorted 128^3 node origins holding a rim block
    /// rimBlockInside's even-neighbour shortcut holds: off-band voxels (a half-width
    /// hw from every triangle) sqrt(3) voxels apart pass a rim no closer than
    /// sqrt(hw^2 - 3/4), where w changes by at most sqrt(3) / (2 pi sqrt(hw^2 - 3/4)),
    /// below kRimCoarseMargin from hw = 1.63 on; narrower bands evaluate every voxel.
    bool coarseOk = false;
    bool has(const Coord& blockOrigin) const { return std::binary_search(blocks.begin(), blocks.end(), blockOrigin); }
    bool hasNode(const Coord& nodeOrigin) const { return std::binary_search(nodes.begin(), nodes.end(), nodeOrigin); }
};

/// The rim edges of the winding triangles (see RimBlocks), in world units; the blocks
/// within rimVoxels of them.
RimBlocks rimBlocks(const std::vector<openvdb::Vec3d>& points, const std::vector<Vec3I>& tris, double vs, double halfWidth,
                    double rimVoxels) {
    RimBlocks rim;
    rim.coarseOk = halfWidth * halfWidth > 0.75 &&
                   std::sqrt(3.0) / (2.0 * M_PI * std::sqrt(halfWidth * halfWidth - 0.75)) < kRimCoarseMargin;
    std::vector<char> use(tris.size(), 1);
    const HugeVector<Edge> edges = edgesOf(tris, use);
    std::vector<std::pair<uint32_t, uint32_t>> rims;
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
        if (j - i != 2 || edges[i].forward == edges[i + 1].forward) rims.emplace_back(edges[i].lo, edges[i].hi);
        i = j;
    }
    if (rims.empty()) return rim;
    // Samples along each edge at most kStep voxels apart; every block within
    // rimVoxels + kStep / 2 of a sample.
    constexpr double kStep = 2.0;
    const double reach = rimVoxels + 0.5 * kStep;
    {
        // The block lists before they are merged: at most a cube of blocks per sample.
        double samples = 0.0;
        for (const auto& e : rims) samples += std::ceil((points[e.second] - points[e.first]).length() / vs / kStep) + 1.0;
        const double perSample = std::pow(std::floor(2.0 * reach / kLeafDim) + 2.0, 3.0);
        checkMemoryBudget(2.0 * samples * perSample * sizeof(Coord),
                          "the rim blocks of " + std::to_string(rims.size()) + " boundary, non-manifold or inconsistent edges");
    }
    std::vector<std::vector<Coord>> found(rims.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, rims.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t e = r.begin(); e != r.end(); ++e) {
            const openvdb::Vec3d a = points[rims[e].first] / vs, b = points[rims[e].second] / vs;
            const int n = std::max(1, int(std::ceil((b - a).length() / kStep)));
            auto& out = found[e];
            for (int k = 0; k <= n; ++k) {
                const openvdb::Vec3d p = a + (b - a) * (double(k) / n);
                Coord lo, hi;
                for (int c = 0; c < 3; ++c) {
                    lo[c] = int(std::floor((p[c] - reach) / kLeafDim)) * kLeafDim;
                    hi[c] = int(std::floor((p[c] + reach) / kLeafDim)) * kLeafDim;
                }
                for (int x = lo.x(); x <= hi.x(); x += kLeafDim)
                    for (int y = lo.y(); y <= hi.y(); y += kLeafDim)
                        for (int z = lo.z(); z <= hi.z(); z += kLeafDim) out.emplace_back(x, y, z);
            }
            std::sort(out.begin(), out.end());
            out.erase(std::unique(out.begin(), out.end()), out.end());
        }
    });
    for (const auto& f : found) rim.blocks.insert(rim.blocks.end(), f.begin(), f.end());
    tbb::parallel_sort(rim.blocks.begin(), rim.blocks.end());
    rim.blocks.erase(std::unique(rim.blocks.begin(), rim.blocks.end()), rim.blocks.end());
    for (const Coord& b : rim.blocks) rim.nodes.push_back(b & ~(kNode1Dim - 1));
    std::sort(rim.nodes.begin(), rim.nodes.end());
    rim.nodes.erase(std::unique(rim.nodes.begin(), rim.nodes.end()), rim.nodes.end());
    return rim;
}

/// Inside flags of a rim block's 512 voxels (RimBlocks), each by its own winding
/// number, but for the voxels off the band (near[n] false: at least a half-width from
/// every triangle, where w is smooth and changes slowly even next to a rim, about
/// 1 / (2 pi rho) per voxel at rho voxels from it): those take the winding number of
/// their block's even-coordinate voxel (at most sqrt(3) voxels away) when it is off the
/// band too and clear of 1/2 by kRimCoarseMargin. Cuts the evaluations of a block off
/// the band from 512 to about 64 (tests/test_mesh.cpp checks the signs against the
/// exact winding number on sieve-like scans). coarseOk false (RimBlocks::coarseOk:
/// a half-width under 1.63 voxels): every voxel is evaluated.
void rimBlockInside(const Coord& o, const bool near[LeafT::NUM_VOXELS], const TriangleBvh& bvh, double vs,
                    bool coarseOk, char inside[LeafT::NUM_VOXELS]) {
    double coarse[LeafT::NUM_VOXELS]; // w at the even voxels off the band
    for (openvdb::Index n = 0; n < LeafT::NUM_VOXELS; ++n) {
        const Coord l = LeafT::offsetToLocalCoord(n);
        const bool even = (l.x() & 1) == 0 && (l.y() & 1) == 0 && (l.z() & 1) == 0;
        if (near[n] || even) {
            const double w = bvh.windingNumber(worldOf(o + l, vs));
            inside[n] = w > kInsideWinding;
            coarse[n] = w;
        }
    }
    for (openvdb::Index n = 0; n < LeafT::NUM_VOXELS; ++n) {
        const Coord l = LeafT::offsetToLocalCoord(n);
        if (near[n] || ((l.x() & 1) == 0 && (l.y() & 1) == 0 && (l.z() & 1) == 0)) continue;
        const openvdb::Index e = LeafT::coordToOffset(Coord(l.x() & ~1, l.y() & ~1, l.z() & ~1));
        if (coarseOk && !near[e] && std::abs(coarse[e] - kInsideWinding) > kRimCoarseMargin) inside[n] = inside[e];
        else inside[n] = bvh.windingNumber(worldOf(o + l, vs)) > kInsideWinding;
    }
}

/// 1r. Rim leaves (RimBlocks): every voxel's inside flag (rimBlockInside), the active
/// ones' sign and the inactive ones +-background; all marked known.
void signRimLeaves(BandLeaves& leaves, KnownSigns& known, const RimBlocks& rim, const TriangleBvh& bvh, double vs,
                   float outside, float inside) {
    if (rim.blocks.empty()) return;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.leafCount()), [&](const tbb::blocked_range<size_t>& r) {
        bool near[LeafT::NUM_VOXELS];
        char in[LeafT::NUM_VOXELS];
        for (size_t li = r.begin(); li != r.end(); ++li) {
            LeafT& leaf = leaves.leaf(li);
            if (!rim.has(leaf.origin())) continue;
            for (openvdb::Index n = 0; n < LeafT::NUM_VOXELS; ++n) near[n] = leaf.isValueOn(n);
            rimBlockInside(leaf.origin(), near, bvh, vs, rim.coarseOk, in);
            for (openvdb::Index n = 0; n < LeafT::NUM_VOXELS; ++n) {
                if (near[n]) leaf.setValueOnly(n, in[n] ? -std::abs(leaf.getValue(n)) : std::abs(leaf.getValue(n)));
                else leaf.setValueOnly(n, in[n] ? inside : outside);
                known[li][n] = 1;
            }
        }
    });
}

/// 1a. Band voxels nearer the surface than kWindingNearVoxels: the sign of their own
/// winding number.
void signNearVoxels(BandLeaves& leaves, KnownSigns& known, const RimBlocks& rim, const TriangleBvh& bvh, double vs) {
    const size_t nLeaves = leaves.leafCount();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nLeaves), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t li = r.begin(); li != r.end(); ++li) {
            LeafT& leaf = leaves.leaf(li);
            known[li].fill(0);
            if (rim.has(leaf.origin())) continue; // signRimLeaves
            for (auto it = leaf.beginValueOn(); it; ++it) {
                if (std::abs(*it) >= float(kWindingNearVoxels * vs)) continue;
                if (bvh.windingNumber(worldOf(it.getCoord(), vs)) > kInsideWinding) it.setValue(-std::abs(*it));
                known[li][it.pos()] = 1;
            }
        }
    });
}

/// 1b. The other band voxels inherit the sign of a signed 6-neighbour b when |a| + |b| >
/// one voxel: then the segment between the two centres cannot meet a triangle (a crossing
/// point x would give |a| + |b| <= |a - x| + |x - b| = one voxel), so for a closed surface
/// the sign cannot change between them. Passes are Jacobi-style (read the previous state,
/// write a copy), so the result does not depend on thread scheduling.
void propagateSigns(BandLeaves& leaves, KnownSigns& known, double vs) {
    const size_t nLeaves = leaves.leafCount();
    std::map<Coord, size_t> leafIndex; // origin -> leaf, for neighbour look-ups
    for (size_t li = 0; li < nLeaves; ++li) leafIndex.emplace(leaves.leaf(li).origin(), li);
    const double link = vs * (1.0 + 1e-6); // strictly more than one voxel apart
    const Coord nb[6] = {Coord(1, 0, 0), Coord(-1, 0, 0), Coord(0, 1, 0), Coord(0, -1, 0), Coord(0, 0, 1), Coord(0, 0, -1)};
    for (int pass = 0; pass < kMaxSignPasses; ++pass) {
        std::vector<std::vector<std::pair<openvdb::Index, bool>>> found(nLeaves); // offset, inside
        tbb::parallel_for(tbb::blocked_range<size_t>(0, nLeaves), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t li = r.begin(); li != r.end(); ++li) {
                const LeafT& leaf = leaves.leaf(li);
                for (auto it = leaf.cbeginValueOn(); it; ++it) {
                    if (known[li][it.pos()]) continue;
                    const Coord c = it.getCoord();
                    for (const Coord& d : nb) {
                        const Coord q = c + d;
                        size_t lj = li;
                        if ((q & ~(kLeafDim - 1)) != leaf.origin()) {
                            const auto f = leafIndex.find(q & ~(kLeafDim - 1));
                            if (f == leafIndex.end()) continue;
                            lj = f->second;
                        }
                        const LeafT& other = leaves.leaf(lj);
                        const openvdb::Index off = LeafT::coordToOffset(q);
                        if (!other.isValueOn(off) || !known[lj][off]) continue;
                        const float v = other.getValue(off);
                        if (std::abs(*it) + std::abs(v) > link) {
                            found[li].emplace_back(it.pos(), v < 0);
                            break;
                        }
                    }
                }
            }
        });
        size_t changed = 0;
        for (size_t li = 0; li < nLeaves; ++li) {
            LeafT& leaf = leaves.leaf(li);
            for (const auto& [off, in] : found[li]) {
                if (in) leaf.setValueOnly(off, -std::abs(leaf.getValue(off)));
                known[li][off] = 1;
            }
            changed += found[li].size();
        }
        if (changed == 0) break;
    }
}

/// 1c. Band voxels the passes did not reach: their own winding number. Then the inactive
/// voxels of band leaves, by a scanline fill from their leaf's band voxels.
void finishBandLeaves(BandLeaves& leaves, const KnownSigns& known, const RimBlocks& rim, const TriangleBvh& bvh, double vs,
                      float outside, float inside) {
    leaves.foreach([&](LeafT& leaf, size_t li) {
        for (auto it = leaf.beginValueOn(); it; ++it)
            if (!known[li][it.pos()] && bvh.windingNumber(worldOf(it.getCoord(), vs)) > kInsideWinding)
                it.setValue(-std::abs(*it));
    });
    openvdb::tools::SignedFloodFillOp<openvdb::FloatTree> leafFill(outside, inside, 0);
    leaves.foreach([&](LeafT& leaf, size_t) {
        if (!rim.has(leaf.origin())) leafFill(leaf); // rim leaves' inactive voxels are set
    });
}

/// An inside block found by classifyBlocks.
struct InsideBlock {
    Coord origin;
    int level = 1; // 1: 8^3 tile, 2: 128^3 tile, 0: voxel-by-voxel leaf
    std::vector<char> insideVoxels;
};

Vec3d blockCentre(const Coord& o, int dim, double vs) {
    const double h = 0.5 * (dim - 1);
    return Vec3d((o.x() + h) * vs, (o.y() + h) * vs, (o.z() + h) * vs);
}

/// The 8^3 block at o by the winding number at its centre; voxel by voxel where that is
/// within kBlockAmbiguity of the threshold.
void classifyLeafBlock(const Coord& o, const TriangleBvh& bvh, double vs, const RimBlocks& rim, std::vector<InsideBlock>& out) {
    if (rim.has(o)) { // voxel by voxel, every voxel off the band
        static const std::array<bool, LeafT::NUM_VOXELS> kOff{};
        InsideBlock b{o, 0, std::vector<char>(LeafT::NUM_VOXELS, 0)};
        rimBlockInside(o, kOff.data(), bvh, vs, rim.coarseOk, b.insideVoxels.data());
        if (std::find(b.insideVoxels.begin(), b.insideVoxels.end(), 1) != b.insideVoxels.end()) out.push_back(std::move(b));
        return;
    }
    const double w = bvh.windingNumber(blockCentre(o, kLeafDim, vs));
    if (w > kInsideWinding + kBlockAmbiguity) {
        out.push_back(InsideBlock{o, 1, {}});
    } else if (w > kInsideWinding - kBlockAmbiguity) {
        InsideBlock b{o, 0, std::vector<char>(LeafT::NUM_VOXELS, 0)};
        bool any = false;
        for (openvdb::Index n = 0; n < LeafT::NUM_VOXELS; ++n) {
            const Coord c = o + LeafT::offsetToLocalCoord(n);
            if (bvh.windingNumber(worldOf(c, vs)) > kInsideWinding) b.insideVoxels[n] = any = true;
        }
        if (any) out.push_back(std::move(b));
    }
}

/// 2. The inside blocks of the index box outside the band leaves, per 128^3 node: the
/// whole node at once where its centre is clearly inside or outside and it has no leaf.
std::vector<std::vector<InsideBlock>> classifyBlocks(const openvdb::FloatTree& tree, const TriangleBvh& bvh, double vs,
                                                     const openvdb::CoordBBox& indexBox, const RimBlocks& rim) {
    std::vector<Coord> node1s;
    auto alignDown = [](int v, int dim) { return int(std::floor(double(v) / dim)) * dim; };
    for (int x = alignDown(indexBox.min().x(), kNode1Dim); x <= indexBox.max().x(); x += kNode1Dim)
        for (int y = alignDown(indexBox.min().y(), kNode1Dim); y <= indexBox.max().y(); y += kNode1Dim)
            for (int z = alignDown(indexBox.min().z(), kNode1Dim); z <= indexBox.max().z(); z += kNode1Dim)
                node1s.emplace_back(x, y, z);
    std::vector<std::vector<InsideBlock>> found(node1s.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, node1s.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            const Coord o = node1s[i];
            const Node1T* node = tree.probeConstNode<Node1T>(o);
            if (node && node->origin() != o) node = nullptr;
            if (!node && !rim.hasNode(o)) { // a node holding a rim block goes block by block
                const double w = bvh.windingNumber(blockCentre(o, kNode1Dim, vs));
                if (w > kInsideWinding + kBlockAmbiguity) {
                    found[i].push_back(InsideBlock{o, 2, {}});
                    continue;
                }
                if (w <= kInsideWinding - kBlockAmbiguity) continue;
            }
            for (int a = 0; a < kNode1Dim; a += kLeafDim)
                for (int b = 0; b < kNode1Dim; b += kLeafDim)
                    for (int c = 0; c < kNode1Dim; c += kLeafDim) {
                        const Coord lo = o.offsetBy(a, b, c);
                        if (node && node->isChildMaskOn(Node1T::coordToOffset(lo))) continue;
                        classifyLeafBlock(lo, bvh, vs, rim, found[i]);
                    }
        }
    });
    return found;
}

/// Signs an unsigned band by the winding number and fills the inside (file comment).
void applyWindingSign(openvdb::FloatGrid& grid, const TriangleBvh& bvh, double vs, double bg,
                      const openvdb::CoordBBox& indexBox, const RimBlocks& rim) {
    openvdb::FloatTree& tree = grid.tree();
    const float outside = float(bg), inside = -float(bg);

    // 1. Band voxels: near ones by their winding number, the others inherit the sign from
    //    a neighbour where that is sure, the rest are evaluated; then the leaves' inactive voxels.
    BandLeaves leaves(tree);
    KnownSigns known(leaves.leafCount());
    signNearVoxels(leaves, known, rim, bvh, vs);
    signRimLeaves(leaves, known, rim, bvh, vs, outside, inside);
    propagateSigns(leaves, known, vs);
    finishBandLeaves(leaves, known, rim, bvh, vs, outside, inside);

    // 2. Every other 8^3 block of the index box: classify by the winding number.
    // Outside the mesh's bounding box (so outside its convex hull) |w| <= 1/2: nothing to do.
    for (auto& list : classifyBlocks(tree, bvh, vs, indexBox, rim))
        for (InsideBlock& b : list) {
            if (b.level > 0) {
                tree.addTile(openvdb::Index(b.level), b.origin, inside, false);
                continue;
            }
            LeafT* leaf = tree.touchLeaf(b.origin);
            for (openvdb::Index n = 0; n < LeafT::NUM_VOXELS; ++n)
                leaf->setValueOff(n, b.insideVoxels[n] ? inside : outside);
        }
}

/// meshToVolume computes exact distances for the voxels around each triangle and
/// widens the band by handing each new voxel the closest triangle of a neighbour;
/// near edges and corners that triangle is not always the closest. One repair pass
/// gives every band voxel the nearest of the triangles closest to its 26 neighbours
/// and itself (distances in double, openvdb::math::closestPointOnTriangleToPoint),
/// computed into a copy so the result does not depend on the visiting order. Returns
/// the voxels changed.
uint64_t repairBandDistances(openvdb::FloatGrid& grid, openvdb::Int32Grid& polygonIndex,
                             const std::vector<openvdb::Vec3d>& ip, const std::vector<Vec3I>& tris,
                             bool renormalized) {
    const double vs = grid.voxelSize()[0];
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(grid.tree());
    const openvdb::Int32Tree& idxTree = polygonIndex.tree();
    struct Update {
        openvdb::Index offset;
        float value;
        int32_t polygon;
    };
    std::vector<std::vector<Update>> updates(leaves.leafCount());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.leafCount()), [&](const tbb::blocked_range<size_t>& r) {
        openvdb::tree::ValueAccessor<const openvdb::Int32Tree> acc(idxTree);
        std::vector<int32_t> cand;
        for (size_t li = r.begin(); li != r.end(); ++li) {
            const LeafT& leaf = leaves.leaf(li);
            for (auto it = leaf.cbeginValueOn(); it; ++it) {
                const Coord c = it.getCoord();
                const double cur = std::abs(double(*it)) / vs; // voxels
                if (!renormalized && cur < kExactCoreVoxels) continue;
                cand.clear();
                for (int dx = -1; dx <= 1; ++dx)
                    for (int dy = -1; dy <= 1; ++dy)
                        for (int dz = -1; dz <= 1; ++dz) {
                            int32_t p = -1;
                            if (acc.probeValue(c.offsetBy(dx, dy, dz), p) && p >= 0 && size_t(p) < tris.size())
                                cand.push_back(p);
                        }
                std::sort(cand.begin(), cand.end());
                cand.erase(std::unique(cand.begin(), cand.end()), cand.end());
                const openvdb::Vec3d q(c.x(), c.y(), c.z());
                // Renormalized values are not distances to any triangle: replace them
                // by the nearest candidate's distance, larger or smaller.
                double best = renormalized ? std::numeric_limits<double>::max() : cur;
                int32_t bestP = -1;
                for (int32_t p : cand) {
                    const Vec3I& t = tris[size_t(p)];
                    openvdb::Vec3d uvw;
                    const openvdb::Vec3d cp = openvdb::math::closestPointOnTriangleToPoint(ip[t[0]], ip[t[1]], ip[t[2]], q, uvw);
                    const double d = (cp - q).length();
                    if (d < best - kRepairTolerance) {
                        best = d;
                        bestP = p;
                    }
                }
                if (bestP >= 0 && std::abs(best - cur) > kRepairTolerance) {
                    const float v = float(best * vs);
                    updates[li].push_back(Update{it.pos(), *it < 0 ? -v : v, bestP});
                }
            }
        }
    });
    uint64_t changed = 0;
    openvdb::tree::ValueAccessor<openvdb::Int32Tree> wacc(polygonIndex.tree());
    for (size_t li = 0; li < updates.size(); ++li) {
        LeafT& leaf = leaves.leaf(li);
        for (const Update& u : updates[li]) {
            leaf.setValueOnly(u.offset, u.value);
            wacc.setValueOn(leaf.offsetToGlobalCoord(u.offset), u.polygon);
        }
        changed += updates[li].size();
    }
    return changed;
}

/// Deactivates voxels at or beyond the band (|value| >= background), keeping their sign.
void trimBand(openvdb::FloatGrid& grid) {
    const float bg = grid.background();
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(grid.tree());
    leaves.foreach([bg](LeafT& leaf, size_t) {
        for (auto it = leaf.beginValueOn(); it; ++it)
            if (std::abs(*it) >= bg) leaf.setValueOff(it.pos(), *it < 0 ? -bg : bg);
    });
}

double meshArea(const TriangleMesh& m) {
    double area = 0.0;
    for (const auto& t : m.triangles)
        area += 0.5 * (m.points[t[1]] - m.points[t[0]]).cross(m.points[t[2]] - m.points[t[0]]).length();
    return area;
}

/// Engine OpenVdb: meshToVolume, then the repair of its propagated distances; adds the
/// stages "distance" and "repair" to res.
void openVdbBand(const TriangleMesh& mesh, const std::vector<openvdb::Vec3d>& ip, const MeshBandOptions& opt, bool flood,
                 MeshBandResult& res) {
    const double vs = opt.voxelSize;
    auto t0 = Clock::now();
    const IndexSpaceMesh adapter{&ip, &mesh.triangles};
    auto xform = openvdb::math::Transform::createLinearTransform(vs);
    const float hw = float(opt.halfWidth);
    // Flood keeps meshToVolume's renormalization: it fixes the sign of voxels right
    // at the surface, but leaves values that are no distance to any triangle, so the
    // repair below recomputes every one of them from the nearest candidate triangle.
    const int flags = flood ? 0 : openvdb::tools::UNSIGNED_DISTANCE_FIELD;
    openvdb::Int32Grid polygonIndex(0);
    res.grid = openvdb::tools::meshToVolume<openvdb::FloatGrid>(adapter, *xform, hw, hw, flags, &polygonIndex);
    res.stages.emplace_back("distance", since(t0));
    t0 = Clock::now();
    // Voxels whose true distance is inside the band but whose propagated one was
    // not are one layer beyond the band: add that layer, repair, trim.
    openvdb::tools::dilateActiveValues(res.grid->tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                       openvdb::tools::IGNORE_TILES);
    for (int pass = 0; pass < kRepairPasses; ++pass)
        if (repairBandDistances(*res.grid, polygonIndex, ip, mesh.triangles, flood) == 0) break;
    trimBand(*res.grid);
    res.grid->setGridClass(openvdb::GRID_LEVEL_SET);
    res.stages.emplace_back("repair", since(t0));
}

} // namespace

const char* toString(MeshEngine e) { return e == MeshEngine::Dmap ? "dmap" : "openvdb"; }

const char* toString(SignMethod s) {
    switch (s) {
    case SignMethod::Auto: return "auto";
    case SignMethod::Flood: return "flood";
    case SignMethod::Winding: return "winding";
    case SignMethod::Unsigned: return "unsigned";
    }
    return "?";
}

BBoxd meshBounds(const TriangleMesh& mesh) {
    BBoxd b;
    for (const auto& t : mesh.triangles)
        for (int k = 0; k < 3; ++k)
            if (t[k] < mesh.points.size()) b.expand(mesh.points[t[k]]);
    return b;
}

MeshBandResult meshToNarrowBand(const TriangleMesh& mesh, const MeshBandOptions& opt) {
    MeshBandResult res;
    tbb::task_arena arena(opt.threaded ? tbb::task_arena::automatic : 1);
    arena.execute([&] {
        auto t0 = Clock::now();
        validateMesh(mesh);
        const BBoxd wb = meshBounds(mesh);
        validateBandRequest(wb, opt.voxelSize, opt.halfWidth);
        Analysis an = analyse(mesh);
        res.topology = an.topology;
        const bool closed = an.topology.boundaryEdges == 0 && an.topology.nonmanifoldEdges == 0;
        res.signUsed = opt.sign == SignMethod::Auto ? (closed ? SignMethod::Flood : SignMethod::Winding) : opt.sign;

        const double vs = opt.voxelSize;
        std::vector<openvdb::Vec3d> ip(mesh.points.size());
        tbb::parallel_for(size_t(0), ip.size(), [&](size_t i) { ip[i] = mesh.points[i] / vs; });
        const bool flood = res.signUsed == SignMethod::Flood;
        // Flood signs by ray crossings, which need each shell oriented one way: a
        // closed mesh with inconsistent edges gets its patches re-oriented first.
        std::vector<Vec3I> oriented;
        if (opt.engine == MeshEngine::Dmap && flood && an.topology.inconsistentEdges > 0) {
            uint64_t flipped = 0, duplicates = 0;
            oriented = windingTriangles(an, &flipped, &duplicates);
            res.topology.flippedTriangles = flipped;
            res.topology.duplicateTriangles = duplicates;
            if (flipped > 0 || duplicates > 0) res.signTriangles = oriented;
        }
        const std::vector<Vec3I>& bandTris = oriented.empty() ? mesh.triangles : oriented;

        // Memory: the band (and, for meshToVolume, its closest-polygon index grid and
        // masks of the same topology, about 1.5 bands more), index-space points, the
        // engine's scratch, and the BVH.
        const double area = meshArea(mesh);
        const double band = estimateBandBytes(area, opt.voxelSize, opt.halfWidth);
        double bytes = double(mesh.points.size()) * sizeof(openvdb::Vec3d);
        if (opt.engine == MeshEngine::Dmap) bytes += band + exactBandScratchBytes(ip, bandTris, opt.halfWidth);
        else bytes += 2.5 * band;
        if (res.signUsed == SignMethod::Winding) bytes += TriangleBvh::estimateBytes(mesh.triangles.size());
        {
            std::ostringstream s;
            s << "the narrow band of a mesh of " << mesh.triangles.size() << " triangles (area " << area
              << ") at voxel size " << opt.voxelSize << ", half-width " << opt.halfWidth << " voxels";
            checkMemoryBudget(bytes, s.str());
        }
        res.stages.emplace_back("topology", since(t0));

        if (opt.engine == MeshEngine::Dmap) {
            ExactBandOptions eo;
            eo.voxelSize = vs;
            eo.halfWidth = opt.halfWidth;
            eo.raySign = flood;
            eo.threaded = opt.threaded;
            ExactBandStats es;
            res.grid = exactMeshBand(ip, bandTris, eo, &es);
            res.stages.emplace_back("bin", es.binSeconds);
            res.stages.emplace_back("distance", es.distanceSeconds);
            if (flood) res.stages.emplace_back("ray_sign", es.signSeconds);
        } else {
            openVdbBand(mesh, ip, opt, flood, res);
        }

        t0 = Clock::now();
        if (res.signUsed == SignMethod::Winding) {
            uint64_t flipped = 0, duplicates = 0;
            const std::vector<Vec3I> wt = windingTriangles(an, &flipped, &duplicates);
            res.topology.flippedTriangles = flipped;
            res.topology.duplicateTriangles = duplicates;
            const TriangleBvh bvh(mesh.points, wt, opt.threaded);
            const int pad = int(std::ceil(opt.halfWidth)) + 1;
            const openvdb::CoordBBox box(
                Coord(int(std::floor(wb.min()[0] / vs)) - pad, int(std::floor(wb.min()[1] / vs)) - pad,
                      int(std::floor(wb.min()[2] / vs)) - pad),
                Coord(int(std::ceil(wb.max()[0] / vs)) + pad, int(std::ceil(wb.max()[1] / vs)) + pad,
                      int(std::ceil(wb.max()[2] / vs)) + pad));
            // Leaves the band repair emptied become tiles first, so that step 2 of
            // applyWindingSign classifies them like any other block.
            res.grid->tree().prune();
            const RimBlocks rim = rimBlocks(mesh.points, wt, vs, opt.halfWidth, opt.halfWidth + kRimExtraVoxels);
            res.topology.rimBlocks = rim.blocks.size();
            applyWindingSign(*res.grid, bvh, vs, opt.halfWidth * vs, box, rim);
            if (flipped > 0 || duplicates > 0) res.signTriangles = wt;
        }
        res.grid->tree().prune();
        res.stages.emplace_back("sign", since(t0));
    });
    return res;
}

openvdb::FloatGrid::Ptr rebuildLevelSet(const openvdb::FloatGrid& grid, double iso, double voxelSize, double halfWidth,
                                        double* maxErr, double* meanErr) {
    const auto xform = openvdb::math::Transform::createLinearTransform(voxelSize);
    const float band = float(halfWidth);
    openvdb::FloatGrid::Ptr out = openvdb::tools::levelSetRebuild(grid, float(iso), band, band, xform.get());
    out->setTransform(xform);
    out->setGridClass(openvdb::GRID_LEVEL_SET);
    out->setName(grid.getName());
    if (grid.getGridClass() != openvdb::GRID_LEVEL_SET) { // a fog volume: no distance to compare with
        if (maxErr) *maxErr = -1.0;
        if (meanErr) *meanErr = -1.0;
        return out;
    }
    const double inBand = double(grid.background());
    double sum = 0, mx = 0;
    uint64_t n = 0;
    const openvdb::FloatGrid::ConstAccessor acc = grid.getConstAccessor(); // the sampler keeps a reference to it
    openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::BoxSampler> in(acc, grid.transform());
    for (auto it = out->cbeginValueOn(); it; ++it) {
        const double ref = in.wsSample(out->indexToWorld(it.getCoord())) - iso;
        if (!(std::abs(ref) < inBand)) continue;
        const double e = std::abs(double(*it) - ref) / voxelSize;
        sum += e;
        mx = std::max(mx, e);
        ++n;
    }
    if (maxErr) *maxErr = mx;
    if (meanErr) *meanErr = n ? sum / double(n) : 0.0;
    return out;
}

} // namespace dmap
