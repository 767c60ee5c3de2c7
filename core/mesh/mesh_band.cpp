// mesh_band.cpp: dmap's exact narrow band of a triangle mesh (see mesh_band.h).
#include "core/mesh/mesh_band.h"

#include "core/base/errors.h"
#include "core/base/huge_pages.h"
#include "core/analytic/shapes.h"

#include <openvdb/tools/SignedFloodFill.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_scan.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

namespace dmap {
namespace {

using openvdb::Coord;
using openvdb::Vec3d;
using openvdb::Vec3I;
using LeafT = openvdb::FloatTree::LeafNodeType;
constexpr int kLeafLog2 = 3, kLeafDim = 8;

/// Half-diagonal of a leaf's voxel centres (voxels): 3.5 * sqrt(3).
const double kLeafHalfDiagonal = 3.5 * std::sqrt(3.0);
/// Half-diagonal of a 4^3 sub-block's voxel centres (voxels): 1.5 * sqrt(3).
const double kSubHalfDiagonal = 1.5 * std::sqrt(3.0);
/// Leaves exist wherever a triangle is within max(halfWidth, this) + the leaf
/// half-diagonal of the leaf centre, so every voxel outside the leaves is at least
/// this far (voxels) from the surface and the signed flood fill of the tiles, which
/// copies signs between adjacent blocks, never copies across the surface.
constexpr double kTileClearanceVoxels = 1.5;
/// Slack on every culling radius (voxels): covers double rounding of the bounds
/// (~1e-9 at 1e7 voxels from the origin), far below anything that changes a value.
constexpr double kCullSlackVoxels = 1e-6;
/// A triangle whose normal length is below this fraction of its longest squared edge
/// is a sliver: its plane is not trusted for the slab cull (the box is used).
constexpr double kSliverRatio = 1e-6;
/// Triangles with a bounding radius up to this (voxels) are sorted by their sphere
/// bound (at most 2 radii loose); larger ones by their exact distance.
constexpr double kSphereBoundRadiusVoxels = 1.0;
/// Leaf coordinates are packed in 21 bits each: |index| < 2^20 * 8 voxels.
constexpr int64_t kKeyOffset = int64_t(1) << 20;

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

uint64_t leafKey(int lx, int ly, int lz) {
    return (uint64_t(lx + kKeyOffset) << 42) | (uint64_t(ly + kKeyOffset) << 21) | uint64_t(lz + kKeyOffset);
}
Coord leafOrigin(uint64_t key) {
    const int64_t m = (int64_t(1) << 21) - 1;
    return Coord(int((int64_t(key >> 42) & m) - kKeyOffset) * kLeafDim,
                 int((int64_t(key >> 21) & m) - kKeyOffset) * kLeafDim, int((int64_t(key) & m) - kKeyOffset) * kLeafDim);
}

struct Tri {
    Vec3d a, b, c;
    Vec3d centre;  // bounding-sphere centre (vertex mean)
    double radius;
    Vec3d normal;  // unit normal (zero for slivers): |normal.p - offset| <= distance
    double offset;
};

/// SDFGen's tie-breaking 2D orientation (Bridson): the sign of y1*x2 - x1*y2, with
/// ties broken by the coordinates so that the sign is antisymmetric and a lattice
/// point on a shared edge lands in exactly one of the two triangles.
int orientation(double x1, double y1, double x2, double y2, double& twiceSignedArea) {
    twiceSignedArea = y1 * x2 - x1 * y2;
    if (twiceSignedArea > 0) return 1;
    if (twiceSignedArea < 0) return -1;
    if (y2 > y1) return 1;
    if (y2 < y1) return -1;
    if (x1 > x2) return 1;
    if (x1 < x2) return -1;
    return 0;
}

/// Point (x0, y0) in the projected triangle; barycentrics a, b, c and the
/// orientation sign (SDFGen's point_in_triangle_2d).
bool pointInTriangle2d(double x0, double y0, double x1, double y1, double x2, double y2, double x3, double y3,
                       double& a, double& b, double& c, int& sign) {
    x1 -= x0; x2 -= x0; x3 -= x0;
    y1 -= y0; y2 -= y0; y3 -= y0;
    const int sa = orientation(x2, y2, x3, y3, a);
    if (sa == 0) return false;
    const int sb = orientation(x3, y3, x1, y1, b);
    if (sb != sa) return false;
    const int sc = orientation(x1, y1, x2, y2, c);
    if (sc != sa) return false;
    const double sum = a + b + c;
    if (sum == 0.0) return false; // vertical triangle: its neighbours carry the crossing
    a /= sum; b /= sum; c /= sum;
    sign = sa;
    return true;
}

struct LeafPair {
    uint64_t key;
    uint32_t tri;
    bool operator<(const LeafPair& o) const { return key != o.key ? key < o.key : tri < o.tri; }
};

struct Crossing {
    uint64_t column;
    double z;
    int32_t sign;  // +1: the triangle's normal points to +z (the upward ray leaves)
    int32_t above; // sum of the signs of this and every later crossing of the column
    bool operator<(const Crossing& o) const {
        if (column != o.column) return column < o.column;
        if (z != o.z) return z < o.z;
        return sign < o.sign;
    }
};

/// Drops the rejected pairs (key ~0) and sorts the rest by leaf with a stable LSD radix
/// sort on the leaf's rank in its bounding box (lexicographic like the key), so pairs
/// of one leaf keep their triangle order: the same result as sorting by (key,
/// triangle), in two or three linear passes instead of a comparison sort.
void sortPairsByLeaf(HugeVector<LeafPair>& pairs) {
    size_t n = 0;
    for (const LeafPair& p : pairs)
        if (p.key != ~uint64_t(0)) pairs[n++] = p;
    pairs.resize(n);
    if (n == 0) return;
    const uint64_t m = (uint64_t(1) << 21) - 1;
    uint64_t lo[3] = {m, m, m}, hi[3] = {0, 0, 0};
    for (const LeafPair& p : pairs)
        for (int k = 0; k < 3; ++k) {
            const uint64_t c = (p.key >> (42 - 21 * k)) & m;
            lo[k] = std::min(lo[k], c);
            hi[k] = std::max(hi[k], c);
        }
    const uint64_t ny = hi[1] - lo[1] + 1, nz = hi[2] - lo[2] + 1;
    auto rank = [&](uint64_t key) {
        return (((key >> 42) & m) - lo[0]) * ny * nz + (((key >> 21) & m) - lo[1]) * nz + ((key & m) - lo[2]);
    };
    const uint64_t maxRank = (hi[0] - lo[0] + 1) * ny * nz; // ranks are below this
    constexpr int kDigitBits = 11;
    HugeVector<LeafPair> tmp(n);
    std::vector<size_t> count(size_t(1) << kDigitBits);
    for (int shift = 0; shift < 64 && (maxRank >> shift) != 0; shift += kDigitBits) {
        std::fill(count.begin(), count.end(), 0);
        for (const LeafPair& p : pairs) ++count[(rank(p.key) >> shift) & ((1u << kDigitBits) - 1)];
        size_t sum = 0;
        for (size_t& c : count) { const size_t t = c; c = sum; sum += t; }
        for (const LeafPair& p : pairs) tmp[count[(rank(p.key) >> shift) & ((1u << kDigitBits) - 1)]++] = p;
        pairs.swap(tmp);
    }
}

uint64_t columnKey(int x, int y) { return (uint64_t(uint32_t(x) ^ 0x80000000u) << 32) | uint64_t(uint32_t(y) ^ 0x80000000u); }

/// Calls f(lx, ly, lz) for every leaf whose centre may lie within R (voxels) of the
/// triangle: the leaves whose centre lies in its box dilated by R, cut to the slab |n.(c - a)| <= R around its
/// plane along the normal's dominant axis (slivers: the whole box).
template <typename F>
void forEachLeafNear(const Tri& t, double R, F&& f) {
    Vec3d lo = t.a, hi = t.a;
    for (const Vec3d* v : {&t.b, &t.c})
        for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], (*v)[k]);
            hi[k] = std::max(hi[k], (*v)[k]);
        }
    int l0[3], l1[3];
    for (int k = 0; k < 3; ++k) {
        l0[k] = int(std::ceil((lo[k] - R - 3.5) / 8.0));
        l1[k] = int(std::floor((hi[k] + R - 3.5) / 8.0));
    }
    const Vec3d& n = t.normal; // zero for slivers (prepare)
    if (n == Vec3d(0.0)) {
        for (int x = l0[0]; x <= l1[0]; ++x)
            for (int y = l0[1]; y <= l1[1]; ++y)
                for (int z = l0[2]; z <= l1[2]; ++z) f(x, y, z);
        return;
    }
    const int m = std::abs(n[0]) >= std::abs(n[1]) ? (std::abs(n[0]) >= std::abs(n[2]) ? 0 : 2)
                                                     : (std::abs(n[1]) >= std::abs(n[2]) ? 1 : 2);
    const int u = (m + 1) % 3, w = (m + 2) % 3;
    const double na = n.dot(t.a);
    const double slack = R + kCullSlackVoxels * (1.0 + (hi - lo).length() + R);
    int l[3];
    for (l[u] = l0[u]; l[u] <= l1[u]; ++l[u])
        for (l[w] = l0[w]; l[w] <= l1[w]; ++l[w]) {
            const double cu = l[u] * 8.0 + 3.5, cw = l[w] * 8.0 + 3.5;
            double a = (na - n[u] * cu - n[w] * cw - slack) / n[m];
            double b = (na - n[u] * cu - n[w] * cw + slack) / n[m];
            if (a > b) std::swap(a, b);
            const int from = std::max(l0[m], int(std::ceil((a - 3.5) / 8.0)));
            const int to = std::min(l1[m], int(std::floor((b - 3.5) / 8.0)));
            for (l[m] = from; l[m] <= to; ++l[m]) f(l[0], l[1], l[2]);
        }
}


/// Leaf culling (voxels): leaves exist within max(halfWidth, kTileClearanceVoxels) of the
/// surface, so a leaf centre counts within that plus the leaf half-diagonal.
double leafHalfWidth(double hw) { return std::max(hw, kTileClearanceVoxels); }
double leafCullRadius(double hw) { return leafHalfWidth(hw) + kLeafHalfDiagonal + kCullSlackVoxels; }

struct Prepared {
    HugeVector<Tri> tris;
    double reach = 0; // voxels from a vertex to the farthest voxel a leaf may hold
    double R = 0;     // leaf culling radius around the leaf centre (voxels)
};

Prepared prepare(const std::vector<Vec3d>& ip, const std::vector<Vec3I>& tris, double hw) {
    Prepared p;
    p.tris.resize(tris.size());
    tbb::parallel_for(size_t(0), tris.size(), [&](size_t i) {
        Tri& t = p.tris[i];
        t.a = ip[tris[i][0]];
        t.b = ip[tris[i][1]];
        t.c = ip[tris[i][2]];
        t.centre = (t.a + t.b + t.c) / 3.0;
        t.radius = std::sqrt(std::max({(t.a - t.centre).lengthSqr(), (t.b - t.centre).lengthSqr(),
                                       (t.c - t.centre).lengthSqr()}));
        const Vec3d n = (t.b - t.a).cross(t.c - t.a);
        const double nl = n.length();
        const double e2 = std::max({(t.b - t.a).lengthSqr(), (t.c - t.a).lengthSqr(), (t.c - t.b).lengthSqr()});
        t.normal = nl > kSliverRatio * e2 ? n / nl : Vec3d(0.0);
        t.offset = t.normal.dot(t.centre);
    });
    p.reach = leafHalfWidth(hw) + kLeafDim; // any voxel of a leaf whose centre is within R
    p.R = leafCullRadius(hw);
    return p;
}

/// Refuses vertices so far from the origin that their leaves' coordinates would not fit
/// the 21 bits of a leaf key.
void checkVertexRange(const std::vector<Vec3d>& ip, double reach) {
    for (const Vec3d& q : ip)
        for (int k = 0; k < 3; ++k)
            if (!(std::abs(q[k]) < double(kKeyOffset - 2) * kLeafDim - reach)) {
                std::ostringstream s;
                s << "a vertex lies " << std::abs(q[k]) << " voxels from the origin; valid: below "
                  << double(kKeyOffset - 2) * kLeafDim - reach << " voxels (use a larger voxel size)";
                throw UserError(s.str());
            }
}

/// (leaf, triangle) pairs sorted by leaf: leaf li's are [leafStart[li], leafStart[li + 1]).
struct LeafBins {
    HugeVector<LeafPair> pairs;
    HugeVector<size_t> leafStart;
    size_t leafCount() const { return leafStart.size() - 1; }
};

/// 1. (leaf, triangle) pairs: count per triangle, place by prefix sum, test, sort.
LeafBins binTriangles(const Prepared& prep) {
    const HugeVector<Tri>& T = prep.tris;
    HugeVector<uint64_t> offset(T.size() + 1, 0);
    tbb::parallel_for(size_t(0), T.size(), [&](size_t i) {
        uint64_t n = 0;
        forEachLeafNear(T[i], prep.R, [&](int, int, int) { ++n; });
        offset[i + 1] = n;
    });
    for (size_t i = 0; i < T.size(); ++i) offset[i + 1] += offset[i];
    LeafBins bins;
    HugeVector<LeafPair>& pairs = bins.pairs;
    pairs.resize(offset.back());
    tbb::parallel_for(size_t(0), T.size(), [&](size_t i) {
        LeafPair* out = pairs.data() + offset[i];
        const Tri& t = T[i];
        const double R2 = prep.R * prep.R;
        forEachLeafNear(t, prep.R, [&](int x, int y, int z) {
            const Vec3d c(x * 8.0 + 3.5, y * 8.0 + 3.5, z * 8.0 + 3.5);
            // Small triangles: the sphere bound is within two radii of exact, and the
            // leaf's sub-blocks cull again; larger ones are worth the exact test.
            const bool keep = (c - t.centre).length() - t.radius <= prep.R &&
                              (t.radius <= kSphereBoundRadiusVoxels || pointTriangleDistanceSquared(c, t.a, t.b, t.c) <= R2);
            *out++ = LeafPair{keep ? leafKey(x, y, z) : ~uint64_t(0), uint32_t(i)};
        });
    });
    HugeVector<uint64_t>().swap(offset);
    sortPairsByLeaf(pairs);
    for (size_t i = 0; i < pairs.size(); ++i)
        if (i == 0 || pairs[i].key != pairs[i - 1].key) bins.leafStart.push_back(i);
    bins.leafStart.push_back(pairs.size());
    return bins;
}

/// 2. Crossings of the z lattice lines, sorted per column, with suffix sums.
std::vector<Crossing> rayCrossings(const HugeVector<Tri>& T) {
    tbb::enumerable_thread_specific<std::vector<Crossing>> local;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, T.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
        auto& out = local.local();
        for (size_t i = r.begin(); i != r.end(); ++i) {
            const Tri& t = T[i];
            const int x0 = int(std::ceil(std::min({t.a[0], t.b[0], t.c[0]})));
            const int x1 = int(std::floor(std::max({t.a[0], t.b[0], t.c[0]})));
            const int y0 = int(std::ceil(std::min({t.a[1], t.b[1], t.c[1]})));
            const int y1 = int(std::floor(std::max({t.a[1], t.b[1], t.c[1]})));
            for (int x = x0; x <= x1; ++x)
                for (int y = y0; y <= y1; ++y) {
                    double a, b, c;
                    int s;
                    if (!pointInTriangle2d(x, y, t.a[0], t.a[1], t.b[0], t.b[1], t.c[0], t.c[1], a, b, c, s)) continue;
                    // SDFGen's sign is -1 for a counter-clockwise projection (normal to +z).
                    out.push_back(Crossing{columnKey(x, y), a * t.a[2] + b * t.b[2] + c * t.c[2], -s, 0});
                }
        }
    });
    std::vector<Crossing> cross;
    size_t n = 0;
    for (auto& v : local) n += v.size();
    cross.reserve(n);
    for (auto& v : local) {
        cross.insert(cross.end(), v.begin(), v.end());
        std::vector<Crossing>().swap(v);
    }
    tbb::parallel_sort(cross.begin(), cross.end());
    for (size_t i = cross.size(); i-- > 0;)
        cross[i].above = cross[i].sign + (i + 1 < cross.size() && cross[i + 1].column == cross[i].column ? cross[i + 1].above : 0);
    return cross;
}

/// A triangle near a sub-block with its distance bound. The culling data travels with the
/// candidate, so the voxel loop streams through one small array instead of the whole mesh.
struct Cand {
    double d;
    Vec3d centre;
    double radius;
    Vec3d normal;
    double offset;
    uint32_t tri;
};
struct CandKey {
    double d;
    uint32_t tri, index;
    bool operator<(const CandKey& o) const { return d != o.d ? d < o.d : tri < o.tri; }
};
/// Per-thread buffers of LeafBuilder, reused from sub-block to sub-block.
struct LeafScratch {
    std::vector<Cand> cand, sorted;
    std::vector<CandKey> keys;
};

/// 3. Leaves: exact distances per voxel, sign from the crossings above it.
struct LeafBuilder {
    const HugeVector<Tri>& T;
    const LeafBins& bins;
    const std::vector<Crossing>& cross; // empty unless raySign
    double hw, vs;
    float bg;
    bool raySign;
    double subR = hw + kSubHalfDiagonal + kCullSlackVoxels; // sub-block culling radius (voxels)

    std::vector<std::unique_ptr<LeafT>> all() const {
        std::vector<std::unique_ptr<LeafT>> leaves(bins.leafCount());
        tbb::enumerable_thread_specific<LeafScratch> scratch;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, bins.leafCount(), 4), [&](const tbb::blocked_range<size_t>& r) {
            LeafScratch& s = scratch.local();
            for (size_t li = r.begin(); li != r.end(); ++li) leaves[li] = makeLeaf(li, s);
        });
        return leaves;
    }

    std::unique_ptr<LeafT> makeLeaf(size_t li, LeafScratch& s) const {
        const Coord org = leafOrigin(bins.pairs[bins.leafStart[li]].key);
        auto leaf = std::make_unique<LeafT>(org, bg, false);
        float dist[LeafT::NUM_VOXELS];
        bool on[LeafT::NUM_VOXELS];
        for (int sb = 0; sb < 8; ++sb) {
            const int sx = (sb >> 2) & 1, sy = (sb >> 1) & 1, sz = sb & 1;
            const Vec3d c4(org[0] + sx * 4 + 1.5, org[1] + sy * 4 + 1.5, org[2] + sz * 4 + 1.5);
            candidates(li, c4, s);
            subBlockDistances(org, sx, sy, sz, c4, s.cand, dist, on);
        }
        if (raySign) signByCrossings(org, dist);
        for (int i = 0; i < int(LeafT::NUM_VOXELS); ++i) {
            if (on[i]) leaf->setValueOn(openvdb::Index(i), dist[i]);
            else leaf->setValueOff(openvdb::Index(i), dist[i]);
        }
        return leaf;
    }

    /// The leaf's triangles near the sub-block centred at c4 into s.cand, sorted by a lower
    /// bound of their distance from c4: the bounding sphere's, tight for small triangles;
    /// larger ones get the exact distance, which makes the voxels' stopping test tight too.
    void candidates(size_t li, const Vec3d& c4, LeafScratch& s) const {
        std::vector<Cand>& cand = s.cand;
        cand.clear();
        for (size_t k = bins.leafStart[li]; k < bins.leafStart[li + 1]; ++k) {
            const Tri& t = T[bins.pairs[k].tri];
            double lb = (c4 - t.centre).length() - t.radius;
            if (lb > subR) continue;
            if (t.radius > kSphereBoundRadiusVoxels) lb = std::sqrt(pointTriangleDistanceSquared(c4, t.a, t.b, t.c));
            if (lb <= subR) cand.push_back(Cand{lb, t.centre, t.radius, t.normal, t.offset, bins.pairs[k].tri});
        }
        // Sort small keys, then gather: cheaper than moving 80-byte candidates.
        s.keys.clear();
        for (uint32_t i = 0; i < uint32_t(cand.size()); ++i) s.keys.push_back(CandKey{cand[i].d, cand[i].tri, i});
        std::sort(s.keys.begin(), s.keys.end());
        s.sorted.clear();
        for (const CandKey& k : s.keys) s.sorted.push_back(cand[k.index]);
        cand.swap(s.sorted);
    }

    /// Unsigned distances of the 4^3 voxels of sub-block (sx, sy, sz) into dist and on
    /// (band voxels), by the sorted candidates.
    void subBlockDistances(const Coord& org, int sx, int sy, int sz, const Vec3d& c4, const std::vector<Cand>& cand,
                           float* dist, bool* on) const {
        int64_t prev = -1;
        for (int x = 0; x < 4; ++x)
            for (int y = 0; y < 4; ++y)
                for (int zz = 0; zz < 4; ++zz) {
                    const int z = (x + y) & 1 ? 3 - zz : zz; // snake order: warm starts stay adjacent
                    const Vec3d v(org[0] + sx * 4 + x, org[1] + sy * 4 + y, org[2] + sz * 4 + z);
                    const double rv = (v - c4).length() + kCullSlackVoxels;
                    double best = hw;
                    int64_t bestT = -1;
                    if (prev >= 0) {
                        const Tri& t = T[size_t(prev)];
                        const double d = std::sqrt(pointTriangleDistanceSquared(v, t.a, t.b, t.c));
                        if (d < best) { best = d; bestT = prev; }
                    }
                    for (const Cand& cd : cand) {
                        if (cd.d - rv >= best) break;
                        if (int64_t(cd.tri) == prev) continue;
                        const double sr = best + cd.radius;
                        if ((v - cd.centre).lengthSqr() >= sr * sr) continue;
                        // The plane's distance bounds the triangle's from below
                        // (slack: the normal's rounding, ~1e-16 relative).
                        if (std::abs(cd.normal.dot(v) - cd.offset) >= best + kCullSlackVoxels) continue;
                        const Tri& t = T[cd.tri];
                        const double d = std::sqrt(pointTriangleDistanceSquared(v, t.a, t.b, t.c));
                        if (d < best) { best = d; bestT = cd.tri; }
                    }
                    if (bestT >= 0) prev = bestT;
                    const int off = ((sx * 4 + x) << 6) | ((sy * 4 + y) << 3) | (sz * 4 + z);
                    const float fv = float(best * vs);
                    on[off] = bestT >= 0 && fv < bg;
                    dist[off] = on[off] ? fv : bg;
                }
    }

    /// Negates the voxels with a non-zero winding count above them (crossings of their column).
    void signByCrossings(const Coord& org, float* dist) const {
        for (int x = 0; x < 8; ++x)
            for (int y = 0; y < 8; ++y) {
                const uint64_t col = columnKey(org[0] + x, org[1] + y);
                auto lo = std::lower_bound(cross.begin(), cross.end(), col,
                                           [](const Crossing& c, uint64_t k) { return c.column < k; });
                auto it = lo;
                for (int z = 0; z < 8; ++z) {
                    const double zv = org[2] + z;
                    while (it != cross.end() && it->column == col && it->z <= zv) ++it;
                    const int w = it != cross.end() && it->column == col ? it->above : 0;
                    if (w != 0) dist[(x << 6) | (y << 3) | z] = -dist[(x << 6) | (y << 3) | z];
                }
            }
    }
};

} // namespace

double exactBandScratchBytes(const std::vector<Vec3d>& ip, const std::vector<Vec3I>& tris, double hw) {
    // Closed-form bounds per triangle (O(1) each, so a request far too big for memory
    // is refused at once): leaf columns of the dilated box times the slab's leaf depth.
    const double R = leafCullRadius(hw);
    double pairs = 0, crossings = 0;
    for (const Vec3I& ti : tris) {
        const Vec3d &a = ip[ti[0]], &b = ip[ti[1]], &c = ip[ti[2]];
        double ext[3], leaves[3];
        for (int k = 0; k < 3; ++k) {
            const double lo = std::min({a[k], b[k], c[k]}), hi = std::max({a[k], b[k], c[k]});
            ext[k] = std::max(0.0, std::floor(hi) - std::ceil(lo) + 1);
            leaves[k] = std::floor((hi - lo + 2 * R) / kLeafDim) + 1;
        }
        Vec3d n = (b - a).cross(c - a);
        const double nl = n.length();
        double box = leaves[0] * leaves[1] * leaves[2];
        if (nl > 0) {
            n /= nl;
            for (int m = 0; m < 3; ++m)
                if (std::abs(n[m]) > 0.5) // dominant axis: slab depth <= 2R / |n_m| / 8 + 2 leaves
                    box = std::min(box, leaves[(m + 1) % 3] * leaves[(m + 2) % 3] *
                                            (std::floor(2 * (R + 1) / std::abs(n[m]) / kLeafDim) + 2));
        }
        pairs += box;
        crossings += ext[0] * ext[1];
    }
    return double(tris.size()) * sizeof(Tri) + 2 * pairs * sizeof(LeafPair) + crossings * sizeof(Crossing);
}

openvdb::FloatGrid::Ptr exactMeshBand(const std::vector<Vec3d>& ip, const std::vector<Vec3I>& triIdx,
                                      const ExactBandOptions& opt, ExactBandStats* stats) {
    const double hw = opt.halfWidth, vs = opt.voxelSize;
    const float bg = float(hw * vs);
    ExactBandStats st;
    auto t0 = Clock::now();
    const Prepared prep = prepare(ip, triIdx, hw);
    checkVertexRange(ip, prep.reach);
    LeafBins bins = binTriangles(prep);
    st.leafCandidates = bins.pairs.size();
    st.binSeconds = since(t0);

    t0 = Clock::now();
    std::vector<Crossing> cross;
    if (opt.raySign) {
        cross = rayCrossings(prep.tris);
        st.crossings = cross.size();
    }
    st.signSeconds = since(t0);

    t0 = Clock::now();
    std::vector<std::unique_ptr<LeafT>> leaves = LeafBuilder{prep.tris, bins, cross, hw, vs, bg, opt.raySign}.all();
    HugeVector<LeafPair>().swap(bins.pairs);
    auto grid = openvdb::FloatGrid::create(bg);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(vs));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    for (auto& l : leaves) grid->tree().addLeaf(l.release());
    st.distanceSeconds = since(t0);

    t0 = Clock::now();
    if (opt.raySign) openvdb::tools::signedFloodFill(grid->tree(), opt.threaded, 1, /*minLevel=*/1);
    grid->tree().prune();
    st.signSeconds += since(t0);
    if (stats) *stats = st;
    return grid;
}

} // namespace dmap
