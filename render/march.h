// march.h: the ray marcher over one NanoVDB level-set grid (float, Fp16, Fp8).
// Internal to the renderer; templated on the NanoVDB build type so the hot loop
// decodes each encoding inline.
//
// The ray is p(t) = o + t * d in index space (voxel centres at integers; t is the
// world distance along the unit world ray, shared by every object). A crossing of
// the trilinear field can only lie in a cell whose 8 corners do not all share the
// ray's sign s0 (inside a cell the field is a convex combination of its corners).
// MarchAccel, built once per grid in parallel, records that per cell and per
// 8^3 block:
//   - per leaf, two 512-bit masks (one per ray sign) of the cells (lower corner in
//     the leaf, upper corners possibly in a neighbour) that have a corner of the
//     other sign: exact, from the decoded values the marcher interpolates, so the
//     encodings need no margin here;
//   - per lower node, two 4096-bit masks of the 8^3 child slots (leaf or tile) with
//     no such cell: "clear" for a ray of that sign.
//   - boxes holding every cell with corners of both signs (startBoxes), from
//     which the renderer rasterises per pixel a start depth (start_depth.h).
// The march, from the start depth:
//  0. next to the surface (nearStep, nearCells): distance steps, then one cell DDA across
//     leaves found with the accessor, solving the cells whose bit is set; after
//     kNearCells cells without a hit, or in a tile, the full march below;
//  1. above the lower nodes (root and upper tiles): a tile value at least
//     kMinLeapValueVoxels from zero with the ray's sign is leapt to the exit of
//     the tile's box (its corners within sqrt(3) voxels keep that sign);
//  2. in a lower node: a 3D DDA over its 16^3 slots tests one bit per 8^3 block;
//     a slot at slot distance k leaps the clear box of slots around it;
//  3. in a slot that is not clear: distance steps, then a 3D DDA over the block's
//     8^3 cells testing one bit per cell. A distance step (safeStep): the stored
//     dv at a lattice point v is a true distance, so the trilinear field (a convex
//     combination of corner values each >= |dv| - |corner - v|) keeps its sign in
//     the ball of radius sqrt(dv^2 - 3/4) around v; the ray advances to where it
//     leaves that ball (less the encoding's error);
//  4. a cell whose bit is set gets its 8 corners fetched and the exact cubic of
//     the trilinear field along the ray; a Lipschitz bound rejects cells the
//     field cannot cross; otherwise the cubic is split at its extrema and the
//     first bracket refined by safeguarded Newton to kRootToleranceVoxels.
// Thin features (a 1-voxel plate) cannot be stepped over: every cell with a
// corner of the other sign that the ray passes through is solved.
// Lazily decoded leaves (core/lazy_leaves.h, float grids from the direct .vdb
// reader): MarchAccel takes their signs; the marcher makes every leaf it looks up
// ready (Marcher::ready, probe) and reads values through nodeOf / nodeAt.
#pragma once

#include "core/grid/lazy_leaves.h"
#include "core/grid/nanovdb_layout.h"
#include "core/analytic/shapes.h"

#include <nanovdb/NanoVDB.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <type_traits>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <vector>
#include <cmath>
#include <limits>
#include <ostream>

namespace dmap::detail {


/// Subtracted from every distance step (voxels): float rounding of stored values
/// and of the step arithmetic, far below the voxel scale.
constexpr double kStepMarginVoxels = 0.02;
/// A distance step shorter than this (voxels) costs more than walking the cell.
constexpr double kMinSphereStepVoxels = 0.5;
/// Moves t past a cell or node face so floor() lands in the next one (voxels);
/// far above double rounding at 1e7 voxels from the origin, far below any feature.
constexpr double kFaceNudgeVoxels = 1e-7;
/// Leaping over a tile is exact when every cell touching it keeps one sign: a tile
/// value of v voxels keeps corners within sqrt(3) voxels at >= v - sqrt(3) > 0.
/// 2 voxels leaves room for the encoding's error.
constexpr double kMinLeapValueVoxels = 2.0;
/// Upper bound on loop iterations per ray and object (a ray crossing a 4096^3 grid
/// diagonally visits about 7000 cells); protects against a malformed grid.
constexpr long kMaxMarchIterations = 50'000'000;
/// Cells (or distance steps) the near-surface walk takes before the full march with
/// its node and block leaps takes over (a ray grazing along the band).
constexpr int kNearCells = 24;

struct MarchHit {
    double t = 0.0;       ///< world distance along the ray
    Vec3d ijk{0.0};       ///< index-space hit point
    int fromSign = 1;     ///< sign of the field before the crossing (+1 outside)
};

inline int signOf(double v) { return v < 0.0 ? -1 : 1; }

/// floor() to int for index coordinates (|x| < 2^31): a truncation and a compare,
/// where std::floor without SSE4.1 costs a dozen instructions on the hot path.
inline int ifloor(double x) {
    const int i = int(x);
    return i - (double(i) > x);
}

/// The axis of the smallest of three face parameters, as if/else would pick it
/// (ties: 1 over 0, 2 over both), by selects: which axis a DDA crosses next is
/// not predictable. tMin: that parameter.
inline int nearestFace(double t0, double t1, double t2, double& tMin) {
    const int a01 = !(t0 < t1);
    const double m01 = a01 ? t1 : t0;
    const bool z = !(m01 < t2);
    tMin = z ? t2 : m01;
    return z ? 2 : a01;
}

/// Per-axis reciprocal of a direction (0 where the component is +-0, never used
/// there), so cell and node exits cost multiplications, not divisions.
struct InvDir {
    double inv[3] = {0.0, 0.0, 0.0};
    InvDir() = default;
    explicit InvDir(const Vec3d& d) {
        for (int a = 0; a < 3; ++a) inv[a] = d[a] != 0.0 ? 1.0 / d[a] : 0.0;
    }
};

/// Exit parameter of the ray from the index box [lo, hi] (hi exclusive for cells),
/// with the direction's reciprocal id.
inline double boxExit(const Vec3d& o, const Vec3d& d, const InvDir& id, const Vec3d& lo, const Vec3d& hi) {
    double t = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        if (d[a] > 0.0) t = std::min(t, (hi[a] - o[a]) * id.inv[a]);
        else if (d[a] < 0.0) t = std::min(t, (lo[a] - o[a]) * id.inv[a]);
        // d[a] == +0 or -0: never leaves through this axis (the +-0 issue).
    }
    return t;
}

/// Clips the ray to the index box [lo, hi]; false if it misses. Zero direction
/// components are handled without dividing by them; one division per axis.
inline bool clipBox(const Vec3d& o, const Vec3d& d, const Vec3d& lo, const Vec3d& hi, double& t0, double& t1) {
    t0 = 0.0;
    t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) {
            if (o[a] < lo[a] || o[a] > hi[a]) return false;
            continue;
        }
        const double inv = 1.0 / d[a];
        double ta = (lo[a] - o[a]) * inv, tb = (hi[a] - o[a]) * inv;
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    return t0 <= t1;
}

/// Trilinear weights combination, corners indexed (dx << 2) | (dy << 1) | dz.
inline double trilinear(const double c[8], double x, double y, double z) {
    const double c00 = c[0] + (c[4] - c[0]) * x, c01 = c[1] + (c[5] - c[1]) * x;
    const double c10 = c[2] + (c[6] - c[2]) * x, c11 = c[3] + (c[7] - c[3]) * x;
    const double c0 = c00 + (c10 - c00) * y, c1 = c01 + (c11 - c01) * y;
    return c0 + (c1 - c0) * z;
}

/// First parameter in [0, len] where the cubic A t^3 + B t^2 + C t + D leaves the
/// sign s0 (D has sign s0). Splits at the cubic's extrema, so each piece is
/// monotone, then refines the first bracket by Illinois regula falsi.
/// fLen: f(len), which the caller has already evaluated (the same expression).
inline bool firstRoot(double A, double B, double C, double D, double len, double fLen, int s0, double tol, double& root) {
    auto f = [&](double t) { return ((A * t + B) * t + C) * t + D; };
    double cuts[4];
    int n = 0;
    // Extrema: 3A t^2 + 2B t + C = 0.
    const double qa = 3.0 * A, qb = 2.0 * B, qc = C;
    // Most cells (a smooth surface, a voxel-long piece of ray) have |f'| bounded away
    // from zero on the whole piece: |f'(t) - C| <= |qb| t + |qa| t^2 < |C| / 2 on
    // [0, len] puts both extrema beyond 1.4 len, so the code below would find none
    // in (0, len) (its rounding is far below 40 %): skip its square root and
    // divisions, which sit on the latency chain of every solved cell.
    const bool monotone = std::abs(qc) > 2.0 * (std::abs(qb) + std::abs(qa) * len) * len;
    if (monotone) {
        // One bracket, [0, len]. One Newton step from the regula falsi point x0, and
        // its error bounded instead of measured: with m1 = |C| / 2 <= |f'| and
        // M2 = |qb| + 2 |qa| len >= |f''| on the piece, |x0 - r| <= |f(x0)| / m1 and
        // |x1 - r| <= M2 / (2 m1) (x0 - r)^2 <= M2 f(x0)^2 / (2 m1^3). Below tol / 4,
        // x1 + tol / 2 lies past the root r by tol / 4 to 3 tol / 4, as the loop
        // below guarantees of its result, without its two more evaluations, its
        // second division and its probe (cells of a smooth surface: about 1e-9
        // voxel after the step). Otherwise the loop below, with the same bracket.
        if (signOf(fLen) == s0) return false;
        const double x0 = D * len / (D - fLen);
        if (x0 > 0.0 && x0 < len) {
            const double f0 = f(x0), d0 = (qa * x0 + qb) * x0 + qc;
            const double x1 = x0 - f0 / d0;
            const double m1 = 0.5 * std::abs(qc), M2 = std::abs(qb) + 2.0 * std::abs(qa) * len;
            if (M2 * f0 * f0 <= 0.5 * tol * m1 * m1 * m1 && x1 > 0.0 && x1 < len) {
                root = std::min(x1 + 0.5 * tol, len);
                return true;
            }
        }
    } else if (std::abs(qa) > 1e-300) {
        const double disc = qb * qb - 4.0 * qa * qc;
        if (disc >= 0.0) {
            const double s = std::sqrt(disc);
            const double q = -0.5 * (qb + (qb >= 0.0 ? s : -s));
            double r1 = q / qa, r2 = q != 0.0 ? qc / q : r1;
            const bool swap = r1 > r2; // by selects: which root is smaller is not predictable
            const double rl = swap ? r2 : r1, rh = swap ? r1 : r2;
            r1 = rl;
            r2 = rh;
            if (r1 > 0.0 && r1 < len) cuts[n++] = r1;
            if (r2 > 0.0 && r2 < len && r2 != r1) cuts[n++] = r2;
        }
    } else if (std::abs(qb) > 1e-300) {
        const double r = -qc / qb;
        if (r > 0.0 && r < len) cuts[n++] = r;
    }
    cuts[n++] = len;
    double a = 0.0, fa = D;
    for (int i = 0; i < n; ++i) {
        const double b = cuts[i];
        const double fb = i == n - 1 ? fLen : f(b); // the last cut is len
        if (signOf(fb) != s0) {
            // Bracket [a, b]: fa has sign s0, fb the other. Newton from the regula falsi
            // point, kept inside the bracket (bisection otherwise); once its step is below
            // the tolerance, a probe just past the iterate closes the bracket.
            double lo = a, hi = b;
            double x = (fa * hi - fb * lo) / (fa - fb);
            if (!(x > lo && x < hi)) x = 0.5 * (lo + hi);
            for (int it = 0; it < 100 && hi - lo > tol; ++it) {
                const double fx = f(x);
                (signOf(fx) == s0 ? lo : hi) = x;
                if (hi - lo <= tol) break;
                const double dfx = (qa * x + qb) * x + qc;
                double xn = dfx != 0.0 ? x - fx / dfx : 0.5 * (lo + hi);
                if (std::abs(xn - x) < 0.5 * tol) xn = x + (x == lo ? 0.5 : -0.5) * tol;
                if (!(xn > lo && xn < hi)) xn = 0.5 * (lo + hi);
                x = xn;
            }
            root = hi; // first point known to be on the far side
            return true;
        }
        a = b;
        fa = fb;
    }
    return false;
}

/// Which cells and blocks of one grid a ray of either sign must examine (see the
/// file comment). Built once per grid and shared read-only by every thread.
template <typename BuildT>
struct MarchAccel {
    using GridT = nanovdb::NanoGrid<BuildT>;
    using AccT = nanovdb::DefaultReadAccessor<BuildT>;
    using LeafT = typename GridT::TreeType::LeafNodeType;
    using LowerT = typename GridT::TreeType::Node1;

    const LeafT* firstLeaf = nullptr;
    const LowerT* firstLower = nullptr;
    size_t leafCount = 0, lowerCount = 0;
    /// [leaf][sign][8]: bit y * 8 + z of word x set = the cell with lower corner at
    /// (x, y, z) in the leaf has a corner of the other sign (sign 0: rays outside).
    std::vector<uint64_t> leafCells;
    /// [lower node][sign][4096]: 0 if child slot n (leaf or tile) holds such a cell,
    /// else the Chebyshev distance (in slots, at most kMaxSlotDistance) from slot n
    /// to the nearest slot of the node that does: a ray in slot n with distance k
    /// can leap the box of slots within k - 1 of n (clamped to the node).
    std::vector<uint8_t> lowerDist;
    static constexpr int kMaxSlotDistance = 16; // a node is 16 slots across

    /// Cells (by lower corner, inclusive) lo..hi: the region [lo, hi + 1] in index space.
    struct CellBox {
        nanovdb::Coord lo, hi;
    };
    /// For the start-depth prepass (render/start_depth.h): boxes that together hold
    /// every cell where the field can change sign: per leaf and per lower-node tile
    /// slot the bounding box of its mixed cells (corners of both signs), plus every
    /// upper-node or root tile the marcher would not leap (|value| below
    /// kMinLeapValueVoxels), grown by one voxel. Empty and startBoxesValid false if
    /// the background itself cannot be leapt.
    std::vector<CellBox> startBoxes;
    bool startBoxesValid = false;

    /// Appends, per 4^3 quarter of a block with cell masks m (see cellMasks), the box
    /// of its mixed cells: a surface crossing the block at a slant has a deep box in
    /// the view direction; quarters keep the start depth within a few voxels of it.
    /// Each box from bit tests per quarter: which x words, y rows and z bits hold a
    /// mixed cell.
    static void mixedBoxes(const nanovdb::Coord& org, const uint64_t m[16], std::vector<CellBox>& out) {
        uint64_t mixed[8], any = 0;
        for (int w = 0; w < 8; ++w) any |= mixed[w] = m[w] & m[8 + w];
        if (!any) return;
        // Bits y * 8 + z of the quarter's y half qy and z half qz.
        constexpr uint64_t kRows[2] = {0x00000000FFFFFFFFull, 0xFFFFFFFF00000000ull};
        constexpr uint64_t kCols[2] = {0x0F0F0F0F0F0F0F0Full, 0xF0F0F0F0F0F0F0F0ull};
        for (int q = 0; q < 8; ++q) {
            const int qx = (q >> 2) & 1, qy = (q >> 1) & 1, qz = q & 1;
            const uint64_t sel = kRows[qy] & kCols[qz];
            uint64_t u = 0;
            uint32_t xs = 0; // bit x: word x has a mixed cell in the quarter
            for (int x = 4 * qx; x < 4 * qx + 4; ++x) {
                const uint64_t p = mixed[x] & sel;
                xs |= uint32_t(p != 0) << x;
                u |= p;
            }
            if (!u) continue;
            uint32_t ys = 0, zs = 0;
            for (int y = 4 * qy; y < 4 * qy + 4; ++y) {
                const uint32_t row = uint32_t((u >> (8 * y)) & 0xFFu);
                ys |= uint32_t(row != 0) << y;
                zs |= row;
            }
            out.push_back({org.offsetBy(__builtin_ctz(xs), __builtin_ctz(ys), __builtin_ctz(zs)),
                           org.offsetBy(31 - __builtin_clz(xs), 31 - __builtin_clz(ys), 31 - __builtin_clz(zs))});
        }
    }

    static size_t signIndex(int s0) { return s0 > 0 ? 0 : 1; }
    const uint64_t* cells(const LeafT* leaf, int s0) const {
        return &leafCells[(size_t(leaf - firstLeaf) * 2 + signIndex(s0)) * 8];
    }
    const uint8_t* dist(const LowerT* node, int s0) const {
        return &lowerDist[(size_t(node - firstLower) * 2 + signIndex(s0)) * LowerT::SIZE];
    }

    /// Slot distances of one node from its 4096 "holds a cell" bits (rows[x][y], bit z),
    /// by repeated 3x3x3 dilation of the bit set: distance k = first dilation reaching n.
    static void slotDistances(const uint16_t blocked[16][16], uint8_t out[4096]) {
        uint16_t cur[16][16], ty[16][16], tz[16][16];
        bool any = false;
        for (int x = 0; x < 16; ++x)
            for (int y = 0; y < 16; ++y) {
                cur[x][y] = blocked[x][y];
                any |= cur[x][y] != 0;
                for (int z = 0; z < 16; ++z) out[x * 256 + y * 16 + z] = (cur[x][y] >> z) & 1 ? 0 : uint8_t(kMaxSlotDistance);
            }
        if (!any) return;
        for (int k = 1; k < kMaxSlotDistance; ++k) {
            for (int x = 0; x < 16; ++x)
                for (int y = 0; y < 16; ++y) {
                    const uint32_t r = cur[x][y];
                    tz[x][y] = uint16_t((r | (r << 1) | (r >> 1)) & 0xFFFFu);
                }
            for (int x = 0; x < 16; ++x)
                for (int y = 0; y < 16; ++y)
                    ty[x][y] = tz[x][y] | (y > 0 ? tz[x][y - 1] : 0) | (y < 15 ? tz[x][y + 1] : 0);
            bool full = true;
            for (int x = 0; x < 16; ++x)
                for (int y = 0; y < 16; ++y) {
                    const uint16_t r = ty[x][y] | (x > 0 ? ty[x - 1][y] : 0) | (x < 15 ? ty[x + 1][y] : 0);
                    for (uint32_t fresh = uint32_t(r & ~cur[x][y]); fresh; fresh &= fresh - 1)
                        out[x * 256 + y * 16 + __builtin_ctz(fresh)] = uint8_t(k);
                    full &= r == 0xFFFFu;
                    tz[x][y] = r; // the next level, kept apart until every row is done
                }
            for (int x = 0; x < 16; ++x)
                for (int y = 0; y < 16; ++y) cur[x][y] = tz[x][y];
            if (full) break;
        }
    }

    /// Signs (bit set = negative) of the 9^3 lattice values from org to org + 8:
    /// rows[x][y] bit z. The block is a leaf or, if leaf is null, a tile of value tile.
    /// A leaf's neighbour block on its + sides: a leaf (index) or a tile (value).
    struct Neighbour {
        int32_t leaf = -1; ///< index from firstLeaf, or -1 for a tile
        float tile = 0.0f; ///< the tile's value (stored units) when leaf < 0
    };
    /// [leaf][b], b = (dx << 2) | (dy << 1) | dz in {0,1}^3 (entry 0 unused): the 7
    /// neighbours whose values the leaf's + face cells read.
    std::vector<Neighbour> leafNeighbours;
    const Neighbour* neighbours(const LeafT* leaf) const { return &leafNeighbours[size_t(leaf - firstLeaf) * 8]; }

    /// first: the grid's first leaf; lazy: its leaves' signs, if they are decoded
    /// lazily (then no leaf value is read). nbOut: if not null, the 7 neighbours
    /// found (indices from first).
    static void blockSigns(const AccT& acc, const nanovdb::Coord& org, const LeafT* leaf, float tile, uint16_t rows[9][9],
                           const LeafT* first, const LazyLeaves* lazy, Neighbour* nbOut = nullptr) {
        const uint64_t* own = lazy && leaf ? lazy->signs(size_t(leaf - first)) : nullptr;
        for (int x = 0; x < 8; ++x) // every one of the 81 rows is assigned once below
            for (int y = 0; y < 8; ++y) {
                uint16_t r = 0;
                if (own) {
                    r = uint16_t((own[x] >> (8 * y)) & 0xFFu);
                } else if (leaf) {
                    if constexpr (std::is_same_v<BuildT, float>) { // 8 compares and two sign masks
                        r = uint16_t(negativeBits8(leaf->data()->mValues + (x * 64 + y * 8)));
                    } else {
                        for (int z = 0; z < 8; ++z) r |= uint16_t(leaf->getValue(uint32_t(x * 64 + y * 8 + z)) < 0.0f) << z;
                    }
                } else if (tile < 0.0f) {
                    r = 0xFF;
                }
                rows[x][y] = r;
            }
        // The 7 neighbour blocks on the + sides: faces, edges and the corner.
        const LeafT* nl[8];
        bool nneg[8]; // tile sign where the neighbour is not a leaf
        for (int b = 1; b < 8; ++b) {
            const nanovdb::Coord q = org.offsetBy(8 * ((b >> 2) & 1), 8 * ((b >> 1) & 1), 8 * (b & 1));
            nl[b] = acc.probeLeaf(q);
            const float tv = nl[b] ? 0.0f : float(acc.getValue(q));
            nneg[b] = !nl[b] && tv < 0.0f;
            if (nbOut) nbOut[b] = nl[b] ? Neighbour{int32_t(nl[b] - first), 0.0f} : Neighbour{-1, tv};
        }
        auto neg = [&](int b, uint32_t x, uint32_t y, uint32_t z) {
            if (!nl[b]) return nneg[b];
            if (lazy) return bool((lazy->signs(size_t(nl[b] - first))[x] >> ((y << 3) | z)) & 1u);
            return nl[b]->getValue((x << 6) | (y << 3) | z) < 0.0f;
        };
        for (uint32_t x = 0; x < 8; ++x)
            for (uint32_t y = 0; y < 8; ++y) rows[x][y] |= uint16_t(neg(1, x, y, 0)) << 8; // +z face
        for (uint32_t x = 0; x < 8; ++x) {
            uint16_t r = 0;
            for (uint32_t z = 0; z < 8; ++z) r |= uint16_t(neg(2, x, 0, z)) << z; // +y face
            rows[x][8] = uint16_t(r | (uint16_t(neg(3, x, 0, 0)) << 8));      // +y+z edge
        }
        for (uint32_t y = 0; y < 8; ++y) {
            uint16_t r = 0;
            for (uint32_t z = 0; z < 8; ++z) r |= uint16_t(neg(4, 0, y, z)) << z; // +x face
            rows[8][y] = uint16_t(r | (uint16_t(neg(5, 0, y, 0)) << 8));      // +x+z edge
        }
        uint16_t r = 0;
        for (uint32_t z = 0; z < 8; ++z) r |= uint16_t(neg(6, 0, 0, z)) << z; // +x+y edge
        rows[8][8] = uint16_t(r | (uint16_t(neg(7, 0, 0, 0)) << 8));      // corner
    }

    /// The two cell masks of a block from its 9^3 signs: out[0..7] cells with a
    /// negative corner (examined by rays outside), out[8..15] with a corner >= 0.
    static void cellMasks(const uint16_t rows[9][9], uint64_t out[16]) {
        for (int x = 0; x < 8; ++x) {
            uint64_t wn = 0, wp = 0;
            for (int y = 0; y < 8; ++y) {
                const uint32_t n = rows[x][y] | rows[x][y + 1] | rows[x + 1][y] | rows[x + 1][y + 1];
                const uint32_t p = (~rows[x][y] | ~rows[x][y + 1] | ~rows[x + 1][y] | ~rows[x + 1][y + 1]) & 0x1FFu;
                wn |= uint64_t((n | (n >> 1)) & 0xFFu) << (8 * y);
                wp |= uint64_t((p | (p >> 1)) & 0xFFu) << (8 * y);
            }
            out[x] = wn;
            out[8 + x] = wp;
        }
    }

    /// Per tile slot (x, y, z) of a lower node, bit z of same[x][y]: the slot and
    /// its 7 + neighbours (x, y, z + 0/1 each; past the node's + faces, the blocks
    /// of the next nodes or tiles, one accessor query each) are all tiles of one
    /// sign, so every cell with a corner in the slot has that sign. By rows of
    /// child and sign bits, not neighbour by neighbour per slot (a node has ~3,600
    /// tile slots; the face slots' 7 accessor queries each were most of the pass).
    static void uniformSlots(const AccT& acc, const LowerT& node, uint16_t same[16][16]) {
        const auto* data = node.data();
        uint32_t C[17][17] = {}, N[17][17] = {}; // bit z: child, negative tile; index 16: the + layer
        for (uint32_t x = 0; x < 16; ++x)
            for (uint32_t y = 0; y < 16; ++y) {
                uint32_t c = 0, g = 0;
                for (uint32_t z = 0; z < 16; ++z) {
                    const uint32_t n = (x << 8) | (y << 4) | z;
                    const bool child = data->isChild(n);
                    c |= uint32_t(child) << z;
                    g |= uint32_t(!child && data->getValue(n) < 0.0f) << z;
                }
                C[x][y] = c;
                N[x][y] = g;
            }
        const nanovdb::Coord org = node.origin();
        auto outside = [&](uint32_t x, uint32_t y, uint32_t z) { // a slot of the + layer
            const nanovdb::Coord q = org.offsetBy(int(x) * 8, int(y) * 8, int(z) * 8);
            const bool child = acc.probeLeaf(q) != nullptr;
            C[x][y] |= uint32_t(child) << z;
            N[x][y] |= uint32_t(!child && acc.getValue(q) < 0.0f) << z;
        };
        for (uint32_t x = 0; x < 17; ++x)
            for (uint32_t y = 0; y < 17; ++y) {
                if (x == 16 || y == 16)
                    for (uint32_t z = 0; z < 17; ++z) outside(x, y, z);
                else
                    outside(x, y, 16);
            }
        for (uint32_t x = 0; x < 16; ++x)
            for (uint32_t y = 0; y < 16; ++y) {
                const uint32_t co = C[x][y] | C[x][y + 1] | C[x + 1][y] | C[x + 1][y + 1];
                const uint32_t no = N[x][y] | N[x][y + 1] | N[x + 1][y] | N[x + 1][y + 1];
                const uint32_t na = N[x][y] & N[x][y + 1] & N[x + 1][y] & N[x + 1][y + 1];
                const uint32_t anyChild = co | (co >> 1), anyNeg = no | (no >> 1), allNeg = na & (na >> 1);
                same[x][y] = uint16_t(~(anyChild | (anyNeg & ~allNeg)) & 0xFFFFu);
            }
    }

    /// The grid's lazily decoded leaves (core/lazy_leaves.h), or null.
    LazyLeaves* lazy = nullptr;

    /// threaded: TBB over leaves and lower nodes (the result does not depend on it).
    /// lazyLeaves: the grid's leaves are decoded on first use (float grids only);
    /// the masks then come from their signs.
    MarchAccel(const GridT& grid, bool threaded, LazyLeaves* lazyLeaves = nullptr) : lazy(lazyLeaves) {
        const auto& tree = grid.tree();
        leafCount = tree.nodeCount(0);
        lowerCount = tree.nodeCount(1);
        if (leafCount) firstLeaf = tree.getFirstLeaf();
        if (lowerCount) firstLower = tree.getFirstLower();
        if (lazy && (!std::is_same_v<BuildT, float> || lazy->count() != leafCount))
            throw std::logic_error("MarchAccel: lazy leaves of another grid");
        leafCells.assign(leafCount * 16, 0);
        leafNeighbours.assign(leafCount * 8, Neighbour{});
        lowerDist.assign(lowerCount * 2 * LowerT::SIZE, 0);
        std::vector<std::vector<CellBox>> lowerBoxes(lowerCount); // per lower node: its leaves' and tiles' boxes
        auto leaves = [&](const tbb::blocked_range<size_t>& r) {
            const AccT acc = grid.getAccessor();
            uint16_t rows[9][9];
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const LeafT* leaf = firstLeaf + i;
                nanovdb::Coord org;
                if (lazy) { // the node is not written yet
                    const auto o = lazy->origin(i);
                    org = nanovdb::Coord(o[0], o[1], o[2]);
                } else {
                    org = leaf->origin();
                }
                blockSigns(acc, org, leaf, 0.0f, rows, firstLeaf, lazy, &leafNeighbours[i * 8]);
                cellMasks(rows, &leafCells[i * 16]);
            }
        };
        auto lowers = [&](const tbb::blocked_range<size_t>& r) {
            const AccT acc = grid.getAccessor();
            uint16_t rows[9][9];
            uint64_t m[16];
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const LowerT* node = firstLower + i;
                const auto* data = node->data();
                uint16_t blocked[2][16][16] = {};
                uint16_t same[16][16];
                uniformSlots(acc, *node, same);
                for (uint32_t n = 0; n < LowerT::SIZE; ++n) {
                    bool clearPos = true, clearNeg = true;
                    if (data->isChild(n)) {
                        const LeafT* leaf = data->getChild(n);
                        const size_t li = size_t(leaf - firstLeaf);
                        if (leaf < firstLeaf || li >= leafCount || firstLeaf + li != leaf)
                            throw std::logic_error("NanoVDB leaves are not stored contiguously");
                        for (int w = 0; w < 8; ++w) {
                            clearPos &= leafCells[li * 16 + w] == 0;
                            clearNeg &= leafCells[li * 16 + 8 + w] == 0;
                        }
                        mixedBoxes(node->origin().offsetBy(int(n >> 8) * 8, int((n >> 4) & 15) * 8, int(n & 15) * 8),
                                   &leafCells[li * 16], lowerBoxes[i]);
                    } else {
                        const float v = data->getValue(n);
                        const uint32_t sx = n >> 8, sy = (n >> 4) & 15, sz = n & 15;
                        if ((same[sx][sy] >> sz) & 1) { // every corner has the tile's sign
                            clearPos = !(v < 0.0f);
                            clearNeg = v < 0.0f;
                        } else {
                            const nanovdb::Coord org = node->origin().offsetBy(int(sx) * 8, int(sy) * 8, int(sz) * 8);
                            blockSigns(acc, org, nullptr, v, rows, firstLeaf, lazy);
                            cellMasks(rows, m);
                            mixedBoxes(org, m, lowerBoxes[i]);
                            for (int w = 0; w < 8; ++w) {
                                clearPos &= m[w] == 0;
                                clearNeg &= m[8 + w] == 0;
                            }
                        }
                    }
                    if (!clearPos) blocked[0][n >> 8][(n >> 4) & 15] |= uint16_t(1u << (n & 15));
                    if (!clearNeg) blocked[1][n >> 8][(n >> 4) & 15] |= uint16_t(1u << (n & 15));
                }
                for (int sg = 0; sg < 2; ++sg) slotDistances(blocked[sg], &lowerDist[(i * 2 + sg) * LowerT::SIZE]);
            }
        };
        if (threaded) {
            tbb::parallel_for(tbb::blocked_range<size_t>(0, leafCount, 256), leaves);
            tbb::parallel_for(tbb::blocked_range<size_t>(0, lowerCount, 1), lowers);
        } else {
            leaves(tbb::blocked_range<size_t>(0, leafCount));
            lowers(tbb::blocked_range<size_t>(0, lowerCount));
        }
        collectStartBoxes(grid, lowerBoxes);
    }

private:
    void collectStartBoxes(const GridT& grid, const std::vector<std::vector<CellBox>>& lowerBoxes) {
        const double invVs = 1.0 / grid.voxelSize()[0];
        const auto& root = grid.tree().root();
        startBoxesValid = double(root.background()) * invVs >= kMinLeapValueVoxels;
        if (!startBoxesValid) return;
        size_t total = 0;
        for (const auto& b : lowerBoxes) total += b.size();
        startBoxes.reserve(total);
        for (const auto& b : lowerBoxes) startBoxes.insert(startBoxes.end(), b.begin(), b.end());
        using UpperT = typename GridT::TreeType::Node2;
        auto tileBox = [&](const nanovdb::Coord& org, int dim) { // grown by one voxel
            startBoxes.push_back({org.offsetBy(-1, -1, -1), org.offsetBy(dim - 1, dim - 1, dim - 1)});
        };
        const auto* rd = root.data();
        for (uint32_t k = 0; k < rd->mTableSize; ++k) {
            const auto* tile = rd->tile(k);
            if (!tile->isChild()) {
                if (std::abs(double(tile->value)) * invVs < kMinLeapValueVoxels) tileBox(tile->origin(), int(UpperT::DIM));
                continue;
            }
            const UpperT* up = rd->getChild(tile);
            const auto* ud = up->data();
            for (uint32_t n = 0; n < UpperT::SIZE; ++n) {
                if (ud->isChild(n) || std::abs(double(ud->getValue(n))) * invVs >= kMinLeapValueVoxels) continue;
                tileBox(up->offsetToGlobalCoord(n), int(LowerT::DIM));
            }
        }
    }
public:
};

template <typename BuildT>
class Marcher {
public:
    using GridT = nanovdb::NanoGrid<BuildT>;
    using AccT = nanovdb::DefaultReadAccessor<BuildT>;
    using LeafT = typename GridT::TreeType::LeafNodeType;
    using LowerT = typename GridT::TreeType::Node1;
    using UpperT = typename GridT::TreeType::Node2;

    /// quantVoxels: worst-case error of the stored distances (voxels). Lazily
    /// decoded leaves: those of accel.lazy.
    Marcher(const GridT& grid, const MarchAccel<BuildT>& accel, double quantVoxels)
        : mGrid(grid), mAccel(accel), mAcc(grid.getAccessor()), mLazy(accel.lazy), mInvVs(1.0 / grid.voxelSize()[0]),
          mQuant(quantVoxels) {}

    const GridT& grid() const { return mGrid; }

    /// The 8 cell corners from c to c + (1,1,1), in voxels.
    void fetchCell(const nanovdb::Coord& c, double v[8]) const { fetchCell(c, probe(c), v); }

    /// Trilinearly interpolated distance (voxels) at an index-space point.
    double sample(const Vec3d& p) const {
        const nanovdb::Coord c(ifloor(p[0]), ifloor(p[1]), ifloor(p[2]));
        return sample(p, c, probe(c));
    }
    /// The same with p's cell c and its leaf (or null) already known.
    double sample(const Vec3d& p, const nanovdb::Coord& c, const LeafT* leaf) const {
        double v[8];
        fetchCell(c, leaf, v);
        return trilinear(v, p[0] - c[0], p[1] - c[1], p[2] - c[2]);
    }

    /// Sign of the trilinear field at p in cell c (leaf: its leaf, or null): in a
    /// leaf cell whose corners share one sign (its bit clear in that sign's cell
    /// mask) the lower corner's sign, without the 8-corner sample.
    int signAt(const Vec3d& p, const nanovdb::Coord& c, const LeafT* leaf) const {
        if (leaf) {
            const uint32_t n = LeafT::CoordToOffset(c);
            const int s = signOf(double(nodeOf(leaf)->getValue(n)));
            if (!((mAccel.cells(leaf, s)[n >> 6] >> (n & 63)) & 1)) return s;
        }
        return signOf(sample(p, c, leaf));
    }

    /// The N^3 lattice values from base to base + (N-1) times scale (mInvVs: voxels),
    /// out[(x * N + y) * N + z]: one tree lookup per leaf the block touches (at most
    /// 8), then direct reads.
    template <int N>
    void gather(const nanovdb::Coord& base, double* out, double scale) const {
        static_assert(N >= 1 && N <= 8, "a block spans at most 2 leaves per axis");
        const LeafT* leaves[2][2][2];
        double tiles[2][2][2];
        const nanovdb::Coord lo = base & ~int(LeafT::MASK);
        const nanovdb::Coord last = base.offsetBy(N - 1, N - 1, N - 1);
        const int nx = (last[0] & ~int(LeafT::MASK)) != lo[0], ny = (last[1] & ~int(LeafT::MASK)) != lo[1],
                  nz = (last[2] & ~int(LeafT::MASK)) != lo[2];
        for (int i = 0; i <= nx; ++i)
            for (int j = 0; j <= ny; ++j)
                for (int k = 0; k <= nz; ++k) {
                    const nanovdb::Coord q = lo.offsetBy(8 * i, 8 * j, 8 * k);
                    const LeafT* leaf = probe(q);
                    leaves[i][j][k] = leaf ? nodeOf(leaf) : nullptr;
                    tiles[i][j][k] = leaf ? 0.0 : double(mAcc.getValue(q)) * scale;
                }
        for (int x = 0; x < N; ++x) {
            const int gx = base[0] + x, i = (gx & ~int(LeafT::MASK)) != lo[0];
            for (int y = 0; y < N; ++y) {
                const int gy = base[1] + y, j = (gy & ~int(LeafT::MASK)) != lo[1];
                for (int z = 0; z < N; ++z) {
                    const int gz = base[2] + z, k = (gz & ~int(LeafT::MASK)) != lo[2];
                    const LeafT* l = leaves[i][j][k];
                    out[(x * N + y) * N + z] =
                        l ? double(l->getValue(uint32_t(((gx & 7) << 6) | ((gy & 7) << 3) | (gz & 7)))) * scale : tiles[i][j][k];
                }
            }
        }
    }

    /// The 12 rows along z of the 4x4x4 lattice block from c - 1 that the 7-sample
    /// stencil at cell c reads, in stored units (not voxels): row r holds the values
    /// at (x, y) = kStencilRows[r] relative to c - 1, z = 0..3. The block lies in the
    /// leaf holding c - 1 and that leaf's + side neighbours (MarchAccel::neighbours):
    /// one tree lookup at most; float rows inside one leaf are one 4-float load.
    static constexpr int kStencilRows[12][2] = {{1, 1}, {1, 2}, {2, 1}, {2, 2}, {0, 1}, {0, 2},
                                                {3, 1}, {3, 2}, {1, 0}, {2, 0}, {1, 3}, {2, 3}};
    void gatherStencil(const nanovdb::Coord& c, float rows[12][4]) const {
        const nanovdb::Coord base = c.offsetBy(-1, -1, -1);
        const LeafT* leaf = probe(base);
        if (!leaf) { // c - 1 in a tile: a lookup per leaf the block touches
            double out[64];
            gather<4>(base, out, 1.0);
            for (int r = 0; r < 12; ++r)
                for (int z = 0; z < 4; ++z) rows[r][z] = float(out[16 * kStencilRows[r][0] + 4 * kStencilRows[r][1] + z]);
            return;
        }
        const uint32_t bx = uint32_t(base[0] & 7), by = uint32_t(base[1] & 7), bz = uint32_t(base[2] & 7);
        // Leaf b = 4 * (x crosses) + 2 * (y crosses) + (z crosses).
        const LeafT* leaves[8] = {nodeOf(leaf)}; // where their values are
        float tiles[8][8]; // a tile neighbour's value, as a row any z offset can read
        { // all 7 (those the block does not reach are not read): no unpredictable branch
            const auto* nb = mAccel.neighbours(leaf);
            for (uint32_t b = 1; b < 8; ++b) {
                leaves[b] = nb[b].leaf >= 0 ? nodeAt(nb[b].leaf) : nullptr;
                std::fill(tiles[b], tiles[b] + 8, nb[b].tile); // (read only for a tile; filled always: no branch)
            }
        }
        // Per axis offset e = 0..3 of the block: the leaf bit and the offset in the leaf.
        uint32_t sx[4], sy[4], ox[4], oy[4];
        for (uint32_t e = 0; e < 4; ++e) {
            sx[e] = ((bx + e) >> 3) << 2;
            sy[e] = ((by + e) >> 3) << 1;
            ox[e] = ((bx + e) & 7) << 6;
            oy[e] = ((by + e) & 7) << 3;
        }
        if constexpr (std::is_same_v<BuildT, float>) {
            // Per block: where its rows start (a tile: its 8-value row, any row offset masked off).
            const float* start[8];
            uint32_t rowMask[8];
            for (uint32_t b = 0; b < 8; ++b) {
                start[b] = leaves[b] ? leaves[b]->data()->mValues : tiles[b];
                rowMask[b] = leaves[b] ? ~0u : 0u;
            }
#pragma GCC unroll 12
            for (int r = 0; r < 12; ++r) {
                const int x = kStencilRows[r][0], y = kStencilRows[r][1];
                const uint32_t bxy = sx[x] | sy[y], oxy = ox[x] + oy[y];
                const float* q0 = start[bxy] + (oxy & rowMask[bxy]);
#if defined(__SSE2__)
                __m128 v;
                if (bz <= 4u) {
                    v = _mm_loadu_ps(q0 + bz);
                } else { // the row crosses into the +z neighbour: z 4..7 here, then 0..3 there
                    const uint32_t b1 = bxy | 1;
                    const __m128 a = _mm_loadu_ps(q0 + 4), c = _mm_loadu_ps(start[b1] + (oxy & rowMask[b1]));
                    const __m128 t = _mm_shuffle_ps(a, c, _MM_SHUFFLE(0, 0, 3, 3)); // a3 a3 c0 c0
                    if (bz == 5) v = _mm_shuffle_ps(a, t, _MM_SHUFFLE(2, 0, 2, 1));      // a1 a2 a3 c0
                    else if (bz == 6) v = _mm_shuffle_ps(a, c, _MM_SHUFFLE(1, 0, 3, 2)); // a2 a3 c0 c1
                    else v = _mm_shuffle_ps(t, c, _MM_SHUFFLE(2, 1, 2, 0));              // a3 c0 c1 c2
                }
                _mm_storeu_ps(rows[r], v);
#else
                const uint32_t b1 = bxy | 1;
                const float* q1 = start[b1] + (oxy & rowMask[b1]);
                for (uint32_t e = 0; e < 4; ++e) rows[r][e] = bz + e > 7u ? q1[bz + e - 8] : q0[bz + e];
#endif
            }
        }
#if defined(__SSE2__)
        else if constexpr (std::is_same_v<BuildT, nanovdb::Fp8>) {
            // As the float rows, decoding code * quantum + minimum (LeafData<Fp8>::getValue,
            // the same float operations) four lanes at a time; a tile is a row of zero
            // codes with quantum 0 and its value as minimum. A row's 4 codes are the
            // 8 + 8 codes of its two z blocks shifted by bz; lanes past z = 7 take the
            // +z block's quantum and minimum.
            static const uint8_t kZeroCodes[8] = {};
            const uint8_t* start[8];
            uint32_t rowMask[8];
            float qn[8], mn[8];
            for (uint32_t b = 0; b < 8; ++b) {
                const auto* d = leaves[b] ? leaves[b]->data() : nullptr;
                start[b] = d ? d->mCode : kZeroCodes;
                rowMask[b] = d ? ~0u : 0u;
                qn[b] = d ? d->mQuantum : 0.0f;
                mn[b] = d ? d->mMinimum : tiles[b][0];
            }
            const __m128 fromNext = _mm_castsi128_ps(_mm_cmpgt_epi32(_mm_set_epi32(3, 2, 1, 0), _mm_set1_epi32(int(7 - bz))));
            const __m128i zero = _mm_setzero_si128();
#pragma GCC unroll 12
            for (int r = 0; r < 12; ++r) {
                const int x = kStencilRows[r][0], y = kStencilRows[r][1];
                const uint32_t bxy = sx[x] | sy[y], oxy = ox[x] + oy[y], b1 = bxy | 1;
                uint64_t a, c;
                std::memcpy(&a, start[bxy] + (oxy & rowMask[bxy]), 8);
                std::memcpy(&c, start[b1] + (oxy & rowMask[b1]), 8);
                const uint32_t codes = uint32_t(bz ? (a >> (8 * bz)) | (c << (64 - 8 * bz)) : a);
                const __m128i c8 = _mm_cvtsi32_si128(int(codes));
                const __m128 cf = _mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_unpacklo_epi8(c8, zero), zero));
                const __m128 q = _mm_or_ps(_mm_and_ps(fromNext, _mm_set1_ps(qn[b1])), _mm_andnot_ps(fromNext, _mm_set1_ps(qn[bxy])));
                const __m128 m = _mm_or_ps(_mm_and_ps(fromNext, _mm_set1_ps(mn[b1])), _mm_andnot_ps(fromNext, _mm_set1_ps(mn[bxy])));
                _mm_storeu_ps(rows[r], _mm_add_ps(_mm_mul_ps(cf, q), m));
            }
        }
#endif
        else {
            for (int r = 0; r < 12; ++r) {
                const int x = kStencilRows[r][0], y = kStencilRows[r][1];
                const uint32_t bxy = sx[x] | sy[y], oxy = ox[x] + oy[y];
                for (uint32_t e = 0; e < 4; ++e) {
                    const uint32_t b = bxy | ((bz + e) >> 3), oz = (bz + e) & 7;
                    rows[r][e] = leaves[b] ? float(leaves[b]->getValue(oxy + oz)) : tiles[b][0];
                }
            }
        }
    }

    /// Finds the first zero crossing of the trilinear field on [t0, t1] (world t).
    /// startSign 0: taken from the field at t0. `log`: prints every step.
    bool march(const Vec3d& o, const Vec3d& d, double t0, double t1, int startSign, MarchHit& hit,
               std::ostream* log = nullptr) const {
        Walk w;
        begin(w, o, d, t0, t1, startSign, log);
        while (w.state == Walk::Stepping && nearStep(w)) {
        }
        return finish(w, hit);
    }

    /// march() (startSign 0, no log) of n <= N rays at once: their distance steps
    /// next to the surface, one dependent chain of loads and square roots per ray,
    /// are interleaved so the chains overlap; then each ray goes on alone. Each
    /// result is march()'s, bit for bit.
    template <int N>
    void marchN(int n, const Vec3d o[], const Vec3d d[], const double t0[], const double t1[], MarchHit hit[],
                bool got[]) const {
        Walk w[N];
        for (int i = 0; i < n; ++i) begin(w[i], o[i], d[i], t0[i], t1[i], 0, nullptr);
        for (bool any = true; any;) { // nearStep() is true exactly while the walk stays Stepping
            any = false;
            for (int i = 0; i < n; ++i)
                if (w[i].state == Walk::Stepping) any |= nearStep(w[i]);
        }
        for (int i = 0; i < n; ++i) got[i] = finish(w[i], hit[i]);
    }

private:
    /// Per-ray constants.
    struct RayState {
        Vec3d o, d;
        InvDir id;
        double perVoxel; ///< world t per voxel along the ray
        int s0;          ///< sign of the field where the ray starts
        long iterations;
        std::ostream* log;
    };
    /// One ray's march between its phases: march() = begin(), nearStep() while
    /// Stepping, finish().
    struct Walk {
        enum State { Stepping, Cells, Miss, Full };
        RayState r;
        double t = 0.0, t1 = 0.0, nudge = 0.0;
        nanovdb::Coord c;
        const LeafT* leaf = nullptr;
        Vec3d p;
        int k = 0;          ///< distance steps taken
        State state = Full; ///< Cells: the near cell walk next; Full: the full march from t
    };

    void begin(Walk& w, const Vec3d& o, const Vec3d& d, double t0, double t1, int startSign, std::ostream* log) const {
        w.r = RayState{o, d, InvDir(d), 1.0 / d.length(), 0, 0, log};
        const Vec3d p0 = o + d * t0;
        const nanovdb::Coord c0(ifloor(p0[0]), ifloor(p0[1]), ifloor(p0[2]));
        const LeafT* leaf0 = probe(c0);
        w.r.s0 = startSign != 0 ? startSign : signAt(p0, c0, leaf0);
        w.nudge = kFaceNudgeVoxels * w.r.perVoxel;
        w.t = t0;
        w.t1 = t1;
        w.c = c0;
        w.leaf = leaf0;
        w.p = p0;
        w.k = 0;
        w.state = leaf0 ? Walk::Stepping : Walk::Full; // in a tile: the full march
    }

    /// One distance step of the walk next to the surface (see nearCells); false
    /// when the steps are over (w.state says what follows).
    bool nearStep(Walk& w) const {
        const nanovdb::Coord org = w.c & ~int(LeafT::MASK);
        const double st = cellStep(w.r, w.leaf, org, w.c, w.p, w.t);
        if (st < kMinSphereStepVoxels) {
            w.state = Walk::Cells;
            return false;
        }
        w.t += st * w.r.perVoxel;
        if (w.t > w.t1) {
            w.state = Walk::Miss;
            return false;
        }
        w.p = w.r.o + w.r.d * w.t;
        const nanovdb::Coord cn(ifloor(w.p[0]), ifloor(w.p[1]), ifloor(w.p[2]));
        if ((cn & ~int(LeafT::MASK)) != org) {
            w.leaf = probe(cn);
            if (!w.leaf) {
                w.state = Walk::Full;
                return false;
            }
        }
        w.c = cn;
        if (++w.k >= kNearCells) {
            w.state = Walk::Cells;
            return false;
        }
        return true;
    }

    /// The rest of the march after the distance steps: the near cell walk (Cells),
    /// then the full march with its node and block leaps.
    bool finish(Walk& w, MarchHit& hit) const {
        RayState& r = w.r;
        const Vec3d &o = r.o, &d = r.d;
        const double t1 = w.t1, nudge = w.nudge;
        std::ostream* log = r.log;
        double t = w.t;
        if (w.state == Walk::Miss) return false;
        if (w.state == Walk::Cells) {
            switch (nearCells(r, t, t1, nudge, hit, w.c, w.leaf)) {
            case Near::Hit: return true;
            case Near::Miss: return false;
            case Near::Continue: break;
            }
        }
        const auto& root = mGrid.tree().root();
        while (t <= t1 && r.iterations < kMaxMarchIterations) {
            ++r.iterations;
            const Vec3d p = o + d * t;
            const nanovdb::Coord ijk(ifloor(p[0]), ifloor(p[1]), ifloor(p[2]));
            const LowerT* lower = nullptr;
            double tv = double(root.background());
            int dim = int(UpperT::DIM); // root tiles and the gaps between them are upper-node aligned
            const auto* tile = (ijk & ~int(LowerT::MASK)) == mLastLowerOrigin ? nullptr : root.probeTile(ijk);
            if (!tile && (ijk & ~int(LowerT::MASK)) == mLastLowerOrigin) {
                lower = mLastLower; // the previous ray's node: no root and upper lookups
            } else if (tile && tile->isChild()) {
                const UpperT* up = root.data()->getChild(tile);
                const uint32_t n = UpperT::CoordToOffset(ijk);
                if (up->data()->isChild(n)) {
                    lower = up->data()->getChild(n);
                    mLastLower = lower;
                    mLastLowerOrigin = lower->origin();
                } else {
                    tv = double(up->data()->getValue(n));
                    dim = int(LowerT::DIM);
                }
            } else if (tile) {
                tv = double(tile->value);
            }
            if (lower) {
                if (log) *log << "  node  t=" << t << " lower node " << lower->origin()[0] << "," << lower->origin()[1] << ","
                              << lower->origin()[2] << "\n";
                double tOut;
                if (marchLower(*lower, r, t, t1, hit, tOut)) return true;
                t = std::max(tOut, t) + nudge;
                continue;
            }
            tv *= mInvVs;
            if (std::abs(tv) >= kMinLeapValueVoxels && signOf(tv) == r.s0) {
                const nanovdb::Coord lo(ijk[0] & ~(dim - 1), ijk[1] & ~(dim - 1), ijk[2] & ~(dim - 1));
                const Vec3d blo(lo[0], lo[1], lo[2]);
                const double te = boxExit(o, d, r.id, blo, blo + Vec3d(dim));
                if (log) *log << "  leap  t=" << t << " tile dim " << dim << " at " << lo[0] << "," << lo[1] << ","
                              << lo[2] << " value " << tv << " vox -> t=" << te << "\n";
                t = std::max(te, t) + nudge;
                continue;
            }
            // A tile that cannot be leapt (near zero or of the other sign): cell by cell.
            const Vec3d lo(ijk[0], ijk[1], ijk[2]);
            const double te = std::max(boxExit(o, d, r.id, lo, lo + Vec3d(1.0)), t);
            if (solveCell(ijk, nullptr, r, t, te, hit)) return true;
            t = te + nudge;
        }
        return false;
    }

public:
    /// Field value and the six samples one voxel apart along each axis (voxels):
    /// the paper's Equation 1 stencil. The 7 trilinear samples share the 32 inner
    /// lattice values of a 4x4x4 block, gathered once (gatherStencil), and their
    /// lerps: along z per row (the three z cells of the 2x2 core rows at once), then
    /// y, then x, in float, 4 lanes (z cells -1, 0, +1) at a time. Float keeps the
    /// samples to ~1e-7 of the band's values: normals within ~1e-5 degrees.
    void stencil(const Vec3d& p, double& f0, double fm[3], double fp[3]) const {
        const double fx = ifloor(p[0]), fy = ifloor(p[1]), fz = ifloor(p[2]);
        const nanovdb::Coord c{int(fx), int(fy), int(fz)};
        alignas(16) float R[12][4]; // kStencilRows order
        gatherStencil(c, R);
        const float ax = float(p[0] - fx), ay = float(p[1] - fy), az = float(p[2] - fz);
        alignas(16) float core[4], rim[4][4];
#if defined(__SSE2__)
        const __m128 vx = _mm_set1_ps(ax), vy = _mm_set1_ps(ay), vz = _mm_set1_ps(az);
        auto lerp = [](__m128 a, __m128 b, __m128 t) { return _mm_add_ps(a, _mm_mul_ps(t, _mm_sub_ps(b, a))); };
        __m128 L[12]; // per row: lane k the lerp between z = k and k + 1 (cell z = k - 1 relative to c)
        for (int r = 0; r < 12; ++r) {
            const __m128 v = _mm_load_ps(R[r]);
            L[r] = lerp(v, _mm_shuffle_ps(v, v, _MM_SHUFFLE(3, 3, 2, 1)), vz);
        }
        // Along y: Y(x, j) between rows (x, j) and (x, j + 1).
        const __m128 y11 = lerp(L[0], L[1], vy), y21 = lerp(L[2], L[3], vy), y01 = lerp(L[4], L[5], vy),
                     y31 = lerp(L[6], L[7], vy), y10 = lerp(L[8], L[0], vy), y20 = lerp(L[9], L[2], vy),
                     y12 = lerp(L[1], L[10], vy), y22 = lerp(L[3], L[11], vy);
        // Along x: the core cell's three z cells, and the x and y shifted cells (lane 1).
        _mm_store_ps(core, lerp(y11, y21, vx));
        _mm_store_ps(rim[0], lerp(y01, y11, vx));
        _mm_store_ps(rim[1], lerp(y21, y31, vx));
        _mm_store_ps(rim[2], lerp(y10, y20, vx));
        _mm_store_ps(rim[3], lerp(y12, y22, vx));
#else
        auto lerp = [](const float* a, const float* b, float t, float* out) {
            for (int k = 0; k < 4; ++k) out[k] = a[k] + t * (b[k] - a[k]);
        };
        float L[12][4];
        for (int r = 0; r < 12; ++r) {
            const float sh[4] = {R[r][1], R[r][2], R[r][3], R[r][3]};
            lerp(R[r], sh, az, L[r]);
        }
        float y11[4], y21[4], y01[4], y31[4], y10[4], y20[4], y12[4], y22[4];
        lerp(L[0], L[1], ay, y11); lerp(L[2], L[3], ay, y21); lerp(L[4], L[5], ay, y01); lerp(L[6], L[7], ay, y31);
        lerp(L[8], L[0], ay, y10); lerp(L[9], L[2], ay, y20); lerp(L[1], L[10], ay, y12); lerp(L[3], L[11], ay, y22);
        lerp(y11, y21, ax, core);
        lerp(y01, y11, ax, rim[0]);
        lerp(y21, y31, ax, rim[1]);
        lerp(y10, y20, ax, rim[2]);
        lerp(y12, y22, ax, rim[3]);
#endif
        f0 = double(core[1]) * mInvVs;
        fm[2] = double(core[0]) * mInvVs; fp[2] = double(core[2]) * mInvVs;
        fm[0] = double(rim[0][1]) * mInvVs; fp[0] = double(rim[1][1]) * mInvVs;
        fm[1] = double(rim[2][1]) * mInvVs; fp[1] = double(rim[3][1]) * mInvVs;
    }

private:
    static constexpr double kRootTolVoxels = 1e-6; // == kRootToleranceVoxels (renderer.h)

    /// Every leaf the marcher reads comes through here (or probe()): with lazily
    /// decoded leaves it is made ready first, i.e. it and the + side neighbours
    /// its cells and stencils read are decoded. One flag test once ready.
    const LeafT* ready(const LeafT* leaf) const {
        if (mLazy && leaf) {
            const size_t i = size_t(leaf - mAccel.firstLeaf);
            if (__builtin_expect(!mLazy->ready(i), 0)) makeReady(i);
        }
        return leaf;
    }
    const LeafT* probe(const nanovdb::Coord& c) const { return ready(mAcc.probeLeaf(c)); }
    /// Where a ready leaf's values are: the grid's node, or its lazily decoded copy.
    /// Leaf pointers stay the grid's (they index MarchAccel's tables).
    const LeafT* nodeOf(const LeafT* leaf) const {
        if constexpr (std::is_same_v<BuildT, float>)
            if (mLazy) return static_cast<const LeafT*>(mLazy->node(size_t(leaf - mAccel.firstLeaf)));
        return leaf;
    }
    /// nodeOf() the leaf of index i (from firstLeaf).
    const LeafT* nodeAt(int32_t i) const {
        if constexpr (std::is_same_v<BuildT, float>)
            if (mLazy) return static_cast<const LeafT*>(mLazy->node(size_t(i)));
        return mAccel.firstLeaf + i;
    }
    __attribute__((noinline)) void makeReady(size_t i) const {
        mLazy->decode(i);
        const auto* nb = mAccel.neighbours(mAccel.firstLeaf + i);
        for (uint32_t b = 1; b < 8; ++b)
            if (nb[b].leaf >= 0) mLazy->decode(size_t(nb[b].leaf));
        mLazy->setReady(i);
    }

    /// Stored value at offset off of block b (MarchAccel::neighbours' numbering, 0: the
    /// leaf itself) of `leaf`, whose neighbour table is nb: a leaf's value or a tile's.
    float blockValue(const LeafT* leaf, const typename MarchAccel<BuildT>::Neighbour* nb, uint32_t b, uint32_t off) const {
        if (b == 0) return float(nodeOf(leaf)->getValue(off));
        return nb[b].leaf >= 0 ? float(nodeAt(nb[b].leaf)->getValue(off)) : nb[b].tile;
    }

    /// The 8 corners of the cell at c; leaf: the leaf holding c, or null.
    void fetchCell(const nanovdb::Coord& c, const LeafT* leaf, double v[8]) const {
        if (leaf && (c[0] & 7) != 7 && (c[1] & 7) != 7 && (c[2] & 7) != 7) {
            const uint32_t o = LeafT::CoordToOffset(c);
            constexpr uint32_t X = 64, Y = 8, Z = 1;
            const uint32_t off[8] = {o, o + Z, o + Y, o + Y + Z, o + X, o + X + Z, o + X + Y, o + X + Y + Z};
            const LeafT* node = nodeOf(leaf);
            for (int i = 0; i < 8; ++i) v[i] = double(node->getValue(off[i])) * mInvVs;
            return;
        }
        if (leaf) { // a cell on the leaf's + faces: corners in the neighbours MarchAccel found
            const auto* nb = mAccel.neighbours(leaf);
            const uint32_t lx = uint32_t(c[0] & 7), ly = uint32_t(c[1] & 7), lz = uint32_t(c[2] & 7);
            for (int i = 0; i < 8; ++i) {
                const uint32_t x = lx + uint32_t((i >> 2) & 1), y = ly + uint32_t((i >> 1) & 1), z = lz + uint32_t(i & 1);
                const uint32_t b = ((x >> 3) << 2) | ((y >> 3) << 1) | (z >> 3);
                const uint32_t off = ((x & 7) << 6) | ((y & 7) << 3) | (z & 7);
                v[i] = double(blockValue(leaf, nb, b, off)) * mInvVs;
            }
            return;
        }
        gather<2>(c, v, mInvVs); // same corner order: (dx << 2) | (dy << 1) | dz
    }

#if defined(__SSE2__)
    /// The 8 corners of the cell at c (voxels) as 4 pairs along z: V[k] holds the
    /// corners (dx, dy, 0) and (dx, dy, 1), k = 2 dx + dy, i.e. fetchCell's v[2k],
    /// v[2k + 1]. Float cells whose z pairs lie in one leaf are 2-float loads.
    void fetchCellPairs(const nanovdb::Coord& c, const LeafT* leaf, __m128d V[4]) const {
        const __m128d s = _mm_set1_pd(mInvVs);
        if constexpr (std::is_same_v<BuildT, float>) {
            auto load2 = [](const float* q) { // 8 bytes (may_alias), widened
                return _mm_cvtps_pd(_mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(q))));
            };
            const uint32_t lx = uint32_t(c[0] & 7), ly = uint32_t(c[1] & 7), lz = uint32_t(c[2] & 7);
            if (leaf && lz == 7) { // on the leaf's + z face: each pair straddles into the +z neighbours
                const auto* nb = mAccel.neighbours(leaf);
                for (uint32_t k = 0; k < 4; ++k) {
                    const uint32_t x = lx + (k >> 1), y = ly + (k & 1);
                    const uint32_t b = ((x >> 3) << 2) | ((y >> 3) << 1), off = ((x & 7) << 6) | ((y & 7) << 3);
                    V[k] = _mm_mul_pd(_mm_set_pd(double(blockValue(leaf, nb, b | 1, off)), double(blockValue(leaf, nb, b, off | 7))), s);
                }
                return;
            }
            if (leaf) {
                const float* q = nodeOf(leaf)->data()->mValues;
                if (lx != 7 && ly != 7) {
                    const uint32_t o = LeafT::CoordToOffset(c);
                    V[0] = _mm_mul_pd(load2(q + o), s);
                    V[1] = _mm_mul_pd(load2(q + o + 8), s);
                    V[2] = _mm_mul_pd(load2(q + o + 64), s);
                    V[3] = _mm_mul_pd(load2(q + o + 72), s);
                    return;
                }
                const auto* nb = mAccel.neighbours(leaf); // on the leaf's + x or y face
                for (uint32_t k = 0; k < 4; ++k) {
                    const uint32_t x = lx + (k >> 1), y = ly + (k & 1);
                    const uint32_t b = ((x >> 3) << 2) | ((y >> 3) << 1);
                    const uint32_t off = ((x & 7) << 6) | ((y & 7) << 3) | lz;
                    if (b == 0) V[k] = load2(q + off);
                    else if (nb[b].leaf >= 0) V[k] = load2(nodeAt(nb[b].leaf)->data()->mValues + off);
                    else V[k] = _mm_set1_pd(double(nb[b].tile));
                    V[k] = _mm_mul_pd(V[k], s);
                }
                return;
            }
        }
        if constexpr (std::is_same_v<BuildT, nanovdb::Fp8>) {
            if (leaf && (c[0] & 7) != 7 && (c[1] & 7) != 7 && (c[2] & 7) != 7) { // fetchCell's first case, inline
                const auto* d = leaf->data();
                const float q = d->mQuantum, m = d->mMinimum;
                const uint32_t o = LeafT::CoordToOffset(c);
                const uint32_t off[4] = {o, o + 8, o + 64, o + 72};
                for (int k = 0; k < 4; ++k) {
                    const uint8_t* p = d->mCode + off[k];
                    V[k] = _mm_mul_pd(_mm_set_pd(double(p[1] * q + m), double(p[0] * q + m)), s);
                }
                return;
            }
        }
        double v[8];
        fetchCell(c, leaf, v);
        for (int k = 0; k < 4; ++k) V[k] = _mm_set_pd(v[2 * k + 1], v[2 * k]);
    }
#endif

    /// Sign test, then the zero of the cubic, in the cell at c entered at t and left at te.
    /// masked: the cell's bit in its leaf's mask is set, so a corner has the other sign.
    bool solveCell(const nanovdb::Coord& c, const LeafT* leaf, RayState& r, double t, double te, MarchHit& hit,
                   bool masked = false) const {
#if defined(__SSE2__)
        // The scalar code below (#else) two corners at a time: the same operations
        // in the same order, so the same bits.
        __m128d V[4];
        fetchCellPairs(c, leaf, V);
        bool mixed = masked;
        if (!masked) {
            const int neg = _mm_movemask_pd(_mm_cmplt_pd(V[0], _mm_setzero_pd())) |
                            (_mm_movemask_pd(_mm_cmplt_pd(V[1], _mm_setzero_pd())) << 2) |
                            (_mm_movemask_pd(_mm_cmplt_pd(V[2], _mm_setzero_pd())) << 4) |
                            (_mm_movemask_pd(_mm_cmplt_pd(V[3], _mm_setzero_pd())) << 6);
            mixed = r.s0 > 0 ? neg != 0 : neg != 0xFF;
        }
        if (r.log) *r.log << "  cell  t=" << t << " " << c[0] << "," << c[1] << "," << c[2]
                          << (mixed ? " sign change" : " one sign") << " -> t=" << te << "\n";
        if (!mixed) return false;
        const Vec3d p = r.o + r.d * t;
        const Vec3d a = p - Vec3d(c[0], c[1], c[2]);
        // cubic(): along x (p + q t per (y, z)), along y (m0 + m1 t + m2 t^2 per z), along z.
        const __m128d a0 = _mm_set1_pd(a[0]), a1 = _mm_set1_pd(a[1]), d0 = _mm_set1_pd(r.d[0]), d1 = _mm_set1_pd(r.d[1]);
        const __m128d E0 = _mm_sub_pd(V[2], V[0]), E1 = _mm_sub_pd(V[3], V[1]);
        const __m128d P0 = _mm_add_pd(V[0], _mm_mul_pd(E0, a0)), P1 = _mm_add_pd(V[1], _mm_mul_pd(E1, a0));
        const __m128d Q0 = _mm_mul_pd(E0, d0), Q1 = _mm_mul_pd(E1, d0);
        const __m128d R = _mm_sub_pd(P1, P0), S = _mm_sub_pd(Q1, Q0);
        const __m128d M0 = _mm_add_pd(P0, _mm_mul_pd(R, a1));
        const __m128d M1 = _mm_add_pd(_mm_add_pd(Q0, _mm_mul_pd(R, d1)), _mm_mul_pd(S, a1));
        const __m128d M2 = _mm_mul_pd(S, d1);
        auto lo = [](__m128d x) { return _mm_cvtsd_f64(x); };
        auto hi = [](__m128d x) { return _mm_cvtsd_f64(_mm_unpackhi_pd(x, x)); };
        const double u0 = hi(M0) - lo(M0), u1 = hi(M1) - lo(M1), u2 = hi(M2) - lo(M2);
        const double D = lo(M0) + u0 * a[2];
        const double C = lo(M1) + u0 * r.d[2] + u1 * a[2];
        const double B = lo(M2) + u1 * r.d[2] + u2 * a[2];
        const double A = u2 * r.d[2];
#else
        double v[8];
        fetchCell(c, leaf, v);
        bool mixed = masked;
        if (!masked)
            for (int i = 0; i < 8; ++i) mixed |= signOf(v[i]) != r.s0;
        if (r.log) *r.log << "  cell  t=" << t << " " << c[0] << "," << c[1] << "," << c[2]
                          << (mixed ? " sign change" : " one sign") << " -> t=" << te << "\n";
        if (!mixed) return false;
        const Vec3d p = r.o + r.d * t;
        double A, B, C, D;
        cubic(v, p - Vec3d(c[0], c[1], c[2]), r.d, A, B, C, D);
#endif
        if (signOf(D) != r.s0) { // crossed within a face nudge: hit here
            hit = {t, p, r.s0};
            return true;
        }
        const double len = te - t, fe = ((A * len + B) * len + C) * len + D;
        {
            // If both ends keep the sign: |df/dt| <= L (per axis the largest corner
            // difference times the direction), so a zero needs |f(0)| + |f(len)| <= L len.
            // L is formed either way and the two tests joined: one branch, whose outcome
            // (about half the cells are rejected) is not predictable.
#if defined(__SSE2__)
            const __m128d sign = _mm_set1_pd(-0.0);
            auto vabs = [&](__m128d x) { return _mm_andnot_pd(sign, x); };
            auto hmax = [&](__m128d x) { return std::max(lo(x), hi(x)); };
            const double gx = hmax(_mm_max_pd(vabs(E0), vabs(E1)));
            const double gy = hmax(_mm_max_pd(vabs(_mm_sub_pd(V[1], V[0])), vabs(_mm_sub_pd(V[3], V[2]))));
            const __m128d z01 = _mm_unpacklo_pd(V[0], V[1]), z11 = _mm_unpackhi_pd(V[0], V[1]); // (v0, v2), (v1, v3)
            const __m128d z23 = _mm_unpacklo_pd(V[2], V[3]), z33 = _mm_unpackhi_pd(V[2], V[3]); // (v4, v6), (v5, v7)
            const double gz = hmax(_mm_max_pd(vabs(_mm_sub_pd(z11, z01)), vabs(_mm_sub_pd(z33, z23))));
#else
            double gx = 0.0, gy = 0.0, gz = 0.0;
            for (int i = 0; i < 4; ++i) {
                gx = std::max(gx, std::abs(v[4 | i] - v[i]));
                gy = std::max(gy, std::abs(v[((i & 2) << 1) | 2 | (i & 1)] - v[((i & 2) << 1) | (i & 1)]));
                gz = std::max(gz, std::abs(v[2 * i + 1] - v[2 * i]));
            }
#endif
            const double L = gx * std::abs(r.d[0]) + gy * std::abs(r.d[1]) + gz * std::abs(r.d[2]);
            const bool sameSign = signOf(fe) == r.s0, bounded = std::abs(D) + std::abs(fe) > L * len * (1.0 + 1e-12);
            if (sameSign & bounded) return false;
        }
        double root;
        if (firstRoot(A, B, C, D, len, fe, r.s0, kRootTolVoxels * r.perVoxel, root)) {
            hit = {t + root, r.o + r.d * (t + root), r.s0};
            if (r.log) *r.log << "  hit   t=" << hit.t << " field there " << sample(hit.ijk) << " vox\n";
            return true;
        }
        return false;
    }

    /// Distance step (voxels) from p along the ray, given the stored distance dv at a
    /// lattice point v with pv = p - v: the trilinear field keeps the ray's sign in the
    /// open ball around v of radius R = sqrt(|dv|^2 - 3/4) (each corner value is a true
    /// distance, >= |dv| - |corner - v|, and the corner weights' squared offsets sum to
    /// at most 3/4 more than |q - v|^2), so the ray may advance to where it leaves that
    /// ball: the chord -b + sqrt(b^2 + R^2 - |pv|^2), b = pv . u (one square root;
    /// longer than R - |pv|). Less the encoding error and kStepMarginVoxels; <= 0 if
    /// dv has the other sign or p is outside the ball.
    double safeStep(const RayState& r, double dv, const Vec3d& pv) const {
        const double a = signOf(dv) == r.s0 ? std::abs(dv) - 2.0 * mQuant : -1.0;
        if (!(a > 0.0)) return -1.0;
        const double inside = a * a - 0.75 - pv.lengthSqr(); // R^2 - |pv|^2
        if (!(inside > 0.0)) return -1.0;
        const double b = pv.dot(r.d) * r.perVoxel;           // u = d / |d| (index space)
        return std::sqrt(b * b + inside) - b - kStepMarginVoxels;
    }

    /// safeStep() from lattice point v of `leaf` for p; logs steps of at least
    /// kMinSphereStepVoxels under `tag`.
    double stepFrom(const RayState& r, const LeafT* leaf, const nanovdb::Coord& v, const Vec3d& p, double t,
                    const char* tag) const {
        const double dv = double(nodeOf(leaf)->getValue(v)) * mInvVs;
        const double st = safeStep(r, dv, p - Vec3d(v[0], v[1], v[2]));
        if (r.log && st >= kMinSphereStepVoxels)
            *r.log << "  " << tag << " t=" << t << " voxel " << v[0] << "," << v[1] << "," << v[2] << " d=" << dv
                   << " vox -> +" << st << " vox\n";
        return st;
    }

    /// stepFrom() the voxel of `leaf` (origin org) nearest p, clamped into the leaf
    /// (any lattice point gives a valid bound; clamping keeps rays that enter
    /// through a face stepping).
    double leafStep(const RayState& r, const LeafT* leaf, const nanovdb::Coord& org, const Vec3d& p, double t,
                    const char* tag) const {
        auto near = [&](int a) { return std::max(org[a], std::min(org[a] + 7, ifloor(p[a] + 0.5))); };
        return stepFrom(r, leaf, nanovdb::Coord(near(0), near(1), near(2)), p, t, tag);
    }

    /// leafStep() for p in cell c of `leaf` (origin org): the voxel nearest p is c or
    /// c + 1 per axis (kept in the leaf), without rounding p again.
    double cellStep(const RayState& r, const LeafT* leaf, const nanovdb::Coord& org, const nanovdb::Coord& c,
                    const Vec3d& p, double t) const {
        auto near = [&](int a) { return std::min(org[a] + 7, c[a] + int(p[a] - c[a] >= 0.5)); };
        return stepFrom(r, leaf, nanovdb::Coord(near(0), near(1), near(2)), p, t, "near step");
    }

    enum class Near { Hit, Miss, Continue };

    /// The walk next to the surface (a start-depth raster puts most rays there):
    /// distance steps while the stored distance allows (nearStep), then this: one
    /// 3D DDA over cells across leaves (a leaf lookup only where the DDA changes
    /// leaf), solving the cells whose bit is set, with none of the node and block
    /// set-up of the full march. Continue (t updated): a tile or kNearCells cells
    /// reached without a hit; the full march goes on from t.
    /// c, leaf: the cell at t and its leaf.
    Near nearCells(RayState& r, double& t, double t1, double nudge, MarchHit& hit, nanovdb::Coord c, const LeafT* leaf) const {
        int step[3];
        double tMax[3];
        for (int a = 0; a < 3; ++a) {
            step[a] = int(r.d[a] > 0.0) - int(r.d[a] < 0.0);
            tMax[a] = step[a] ? (c[a] + (step[a] > 0) - r.o[a]) * r.id.inv[a] : std::numeric_limits<double>::infinity();
        }
        const uint64_t* mask = mAccel.cells(leaf, r.s0);
        for (int k = 0; k < kNearCells; ++k) {
            double tFace;
            const int a = nearestFace(tMax[0], tMax[1], tMax[2], tFace);
            const double te = std::max(tFace, t);
            const uint32_t n = LeafT::CoordToOffset(c);
            if ((mask[n >> 6] >> (n & 63)) & 1) {
                if (solveCell(c, leaf, r, t, te, hit, true)) return Near::Hit;
            } else if (r.log) {
                *r.log << "  near cell " << c[0] << "," << c[1] << "," << c[2] << " clear -> t=" << te << "\n";
            }
            t = te;
            if (t > t1) return Near::Miss;
            c[a] += step[a];
            tMax[a] = (c[a] + (step[a] > 0) - r.o[a]) * r.id.inv[a];
            if ((c[a] & int(LeafT::MASK)) == (step[a] > 0 ? 0 : int(LeafT::MASK))) { // into the next leaf
                leaf = probe(c);
                if (!leaf) {
                    t += nudge;
                    return Near::Continue;
                }
                mask = mAccel.cells(leaf, r.s0);
            }
        }
        t += nudge;
        return Near::Continue;
    }

    /// 3D DDA over the 16^3 child slots (8^3 voxels each) of one lower node from t:
    /// a slot at distance k >= 2 from the nearest slot that is not clear leaps the
    /// box of slots within k - 1 of it; a clear slot at distance 1 is one DDA step;
    /// a slot that is not clear is marched cell by cell.
    /// false: no hit in the node; tOut is where the ray leaves it (or passes t1).
    bool marchLower(const LowerT& node, RayState& r, double t, double t1, MarchHit& hit, double& tOut) const {
        const nanovdb::Coord org = node.origin();
        const uint8_t* dist = mAccel.dist(&node, r.s0);
        const auto* data = node.data();
        int step[3];
        for (int a = 0; a < 3; ++a) step[a] = r.d[a] > 0.0 ? 1 : (r.d[a] < 0.0 ? -1 : 0);
        // Face parameter of slot s along axis a: (base[a] + 8 s) * inv[a].
        const double base[3] = {org[0] + 8.0 * (step[0] > 0) - r.o[0], org[1] + 8.0 * (step[1] > 0) - r.o[1],
                                org[2] + 8.0 * (step[2] > 0) - r.o[2]};
        constexpr double inf = std::numeric_limits<double>::infinity();
        int s[3];
        double tMax[3];
        auto face = [&](int a) { return step[a] == 0 ? inf : (base[a] + 8.0 * s[a]) * r.id.inv[a]; };
        auto locate = [&](double tt) { // slot and face parameters at tt
            const Vec3d p = r.o + r.d * tt;
            for (int a = 0; a < 3; ++a) {
                s[a] = std::max(0, std::min(15, ifloor((p[a] - org[a]) * 0.125)));
                tMax[a] = face(a);
            }
        };
        locate(t);
        double tEntry = t;
        long it = r.iterations;
        for (;;) {
            ++it;
            const uint32_t n = (uint32_t(s[0]) << 8) | (uint32_t(s[1]) << 4) | uint32_t(s[2]);
            const int k = dist[n];
            if (k >= 2) {
                // Leap the clear box of slots [s - (k-1), s + (k-1)] within the node.
                double te = inf;
                int ax = 0;
                for (int a = 0; a < 3; ++a) {
                    if (step[a] == 0) continue;
                    const int edge = step[a] > 0 ? std::min(16, s[a] + k) : std::max(0, s[a] - (k - 1));
                    const double ta = (org[a] + 8.0 * edge - r.o[a]) * r.id.inv[a];
                    if (ta < te) {
                        te = ta;
                        ax = a;
                    }
                }
                te = std::max(te, tEntry);
                const int next = step[ax] > 0 ? std::min(16, s[ax] + k) : std::max(0, s[ax] - (k - 1)) - 1;
                if (te > t1 || next < 0 || next > 15 || it >= kMaxMarchIterations) {
                    r.iterations = it;
                    tOut = te;
                    return false;
                }
                tEntry = te;
                locate(te);
                s[ax] = next; // exactly the slot beyond the exit face
                tMax[ax] = face(ax);
                continue;
            }
            double te;
            const int a = nearestFace(tMax[0], tMax[1], tMax[2], te);
            if (k == 0) {
                const nanovdb::Coord so = org.offsetBy(8 * s[0], 8 * s[1], 8 * s[2]);
                const LeafT* leaf = data->isChild(n) ? ready(data->getChild(n)) : nullptr;
                r.iterations = it;
                if (marchBlock(so, leaf, r, std::max(tEntry, t), te, t1, hit)) return true;
                it = r.iterations;
            }
            tEntry = te;
            s[a] += step[a];
            if (tEntry > t1 || unsigned(s[a]) > 15u || it >= kMaxMarchIterations) {
                r.iterations = it;
                tOut = tEntry;
                return false;
            }
            tMax[a] = face(a);
        }
    }

    /// One 8^3 block (a leaf, or a tile if leaf is null) entered at t and left at tB:
    /// distance steps, then a 3D DDA over its cells solving those whose bit is set
    /// (every cell of a tile).
    bool marchBlock(const nanovdb::Coord& org, const LeafT* leaf, RayState& r, double t, double tB, double t1,
                    MarchHit& hit) const {
        if (r.log) *r.log << "  block t=" << t << (leaf ? " leaf " : " tile ") << org[0] << "," << org[1] << "," << org[2] << "\n";
        const uint64_t* mask = leaf ? mAccel.cells(leaf, r.s0) : nullptr;
        if (leaf) {
            // Distance steps while the nearest voxel is in this leaf and far enough.
            for (;;) {
                const double st = leafStep(r, leaf, org, r.o + r.d * t, t, "step ");
                if (st < kMinSphereStepVoxels) break;
                t += st * r.perVoxel;
                if (t >= tB) return false;
            }
        }
        const Vec3d p = r.o + r.d * t;
        // Scalar DDA state (no arrays indexed by the axis: they stay in registers).
        const int sx = r.d[0] > 0.0 ? 1 : (r.d[0] < 0.0 ? -1 : 0), sy = r.d[1] > 0.0 ? 1 : (r.d[1] < 0.0 ? -1 : 0),
                  sz = r.d[2] > 0.0 ? 1 : (r.d[2] < 0.0 ? -1 : 0);
        // Face parameter of cell c along an axis: (base + c) * inv.
        const double bx = org[0] + (sx > 0) - r.o[0], by = org[1] + (sy > 0) - r.o[1], bz = org[2] + (sz > 0) - r.o[2];
        const double ix = r.id.inv[0], iy = r.id.inv[1], iz = r.id.inv[2];
        constexpr double inf = std::numeric_limits<double>::infinity();
        int cx = std::max(0, std::min(7, ifloor(p[0] - org[0])));
        int cy = std::max(0, std::min(7, ifloor(p[1] - org[1])));
        int cz = std::max(0, std::min(7, ifloor(p[2] - org[2])));
        double tx = sx ? (bx + cx) * ix : inf, ty = sy ? (by + cy) * iy : inf, tz = sz ? (bz + cz) * iz : inf;
        long it = r.iterations;
        for (;;) {
            ++it;
            double te;
            const int a = nearestFace(tx, ty, tz, te);
            te = std::max(te, t);
            if (!mask || ((mask[cx] >> (cy * 8 + cz)) & 1)) {
                r.iterations = it;
                if (solveCell(org.offsetBy(cx, cy, cz), leaf, r, t, te, hit, mask != nullptr)) return true;
            }
            t = te;
            bool inside;
            if (a == 0) {
                cx += sx;
                inside = unsigned(cx) < 8u;
                tx = (bx + cx) * ix;
            } else if (a == 1) {
                cy += sy;
                inside = unsigned(cy) < 8u;
                ty = (by + cy) * iy;
            } else {
                cz += sz;
                inside = unsigned(cz) < 8u;
                tz = (bz + cz) * iz;
            }
            if (!inside || t > t1 || it >= kMaxMarchIterations) {
                r.iterations = it;
                return false;
            }
        }
    }

    /// Coefficients of the trilinear field along q(t) = a + t d inside the unit cell:
    /// the lerps along x, y, z applied to polynomials in t (linear, quadratic, cubic).
    static void cubic(const double c[8], const Vec3d& a, const Vec3d& d, double& A, double& B, double& C, double& D) {
        double p[4], q[4]; // along x, for (y, z) = i: p + q t
        for (int i = 0; i < 4; ++i) {
            const double e = c[4 | i] - c[i];
            p[i] = c[i] + e * a[0];
            q[i] = e * d[0];
        }
        double m[2][3]; // along y, for z = 0, 1: m0 + m1 t + m2 t^2
        for (int z = 0; z < 2; ++z) {
            const double r = p[2 | z] - p[z], s = q[2 | z] - q[z];
            m[z][0] = p[z] + r * a[1];
            m[z][1] = q[z] + r * d[1] + s * a[1];
            m[z][2] = s * d[1];
        }
        const double u0 = m[1][0] - m[0][0], u1 = m[1][1] - m[0][1], u2 = m[1][2] - m[0][2];
        D = m[0][0] + u0 * a[2];
        C = m[0][1] + u0 * d[2] + u1 * a[2];
        B = m[0][2] + u1 * d[2] + u2 * a[2];
        A = u2 * d[2];
    }

    const GridT& mGrid;
    const MarchAccel<BuildT>& mAccel;
    AccT mAcc;
    LazyLeaves* mLazy; ///< shared by every thread's Marcher (decode() is thread-safe)
    /// The lower node the last lookup went through (one Marcher per thread and task).
    mutable const LowerT* mLastLower = nullptr;
    mutable nanovdb::Coord mLastLowerOrigin{std::numeric_limits<int>::min()};
    double mInvVs;
    double mQuant;
};

} // namespace dmap::detail
