// march.h: the ray marcher over one NanoVDB level-set grid (float, Fp16, Fp8).
// Internal to the renderer; templated on the NanoVDB build type so the hot loop
// decodes each encoding inline.
//
// The ray is p(t) = o + t * d in index space (voxel centres at integers; t is the
// world distance along the unit world ray, shared by every object). The march:
//  1. outside leaves: the value is an inactive tile (or the background); if it is at
//     least kMinLeapValueVoxels from zero no cell touching it can hold a zero, so
//     the ray leaps to the exit of that tile's node (getDim), HDDA style; inside
//     a lower node a DDA over its 16^3 child slots does this per 8^3 block, and
//     also passes leaves whose stored min/max keep them that far from zero;
//  2. inside a leaf: the stored distance dv at the nearest voxel centre v is a true
//     distance, so the trilinear field (a convex combination of corner values that
//     are each >= |dv| - |corner - v|) cannot reach zero within a ball of radius
//     sqrt(dv^2 - 3/4) - |p - v| (sum of corner weights times squared corner
//     offsets <= 3/4); the ray jumps by that much (less the encoding's error);
//  3. near the surface, cell by cell: the 8 corner signs are tested first, and only
//     a cell with a sign change gets the exact cubic of the trilinear field along
//     the ray, split at its extrema, first bracket refined by Illinois regula falsi
//     to kRootToleranceVoxels. Thin features (a 1-voxel plate) cannot be stepped
//     over: every cell the ray passes through near the surface is tested.
#pragma once

#include "core/shapes.h"

#include <nanovdb/NanoVDB.h>

#include <algorithm>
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

struct MarchHit {
    double t = 0.0;       ///< world distance along the ray
    Vec3d ijk{0.0};       ///< index-space hit point
    int fromSign = 1;     ///< sign of the field before the crossing (+1 outside)
};

inline int signOf(double v) { return v < 0.0 ? -1 : 1; }

/// Exit parameter of the ray from the index box [lo, hi] (hi exclusive for cells).
inline double boxExit(const Vec3d& o, const Vec3d& d, const Vec3d& lo, const Vec3d& hi) {
    double t = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        if (d[a] > 0.0) t = std::min(t, (hi[a] - o[a]) / d[a]);
        else if (d[a] < 0.0) t = std::min(t, (lo[a] - o[a]) / d[a]);
        // d[a] == +0 or -0: never leaves through this axis (the +-0 issue).
    }
    return t;
}

/// Per-axis reciprocal of a direction (0 where the component is +-0, never used
/// there), so cell and node exits cost multiplications, not divisions.
struct InvDir {
    double inv[3];
    explicit InvDir(const Vec3d& d) {
        for (int a = 0; a < 3; ++a) inv[a] = d[a] != 0.0 ? 1.0 / d[a] : 0.0;
    }
};

/// boxExit() with a precomputed reciprocal direction.
inline double boxExit(const Vec3d& o, const Vec3d& d, const InvDir& id, const Vec3d& lo, const Vec3d& hi) {
    double t = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        if (d[a] > 0.0) t = std::min(t, (hi[a] - o[a]) * id.inv[a]);
        else if (d[a] < 0.0) t = std::min(t, (lo[a] - o[a]) * id.inv[a]);
    }
    return t;
}

/// Clips the ray to the index box [lo, hi]; false if it misses. Zero direction
/// components are handled without dividing by them.
inline bool clipBox(const Vec3d& o, const Vec3d& d, const Vec3d& lo, const Vec3d& hi, double& t0, double& t1) {
    t0 = 0.0;
    t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) {
            if (o[a] < lo[a] || o[a] > hi[a]) return false;
            continue;
        }
        double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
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
inline bool firstRoot(double A, double B, double C, double D, double len, int s0, double tol, double& root) {
    auto f = [&](double t) { return ((A * t + B) * t + C) * t + D; };
    double cuts[4];
    int n = 0;
    // Extrema: 3A t^2 + 2B t + C = 0.
    const double qa = 3.0 * A, qb = 2.0 * B, qc = C;
    if (std::abs(qa) > 1e-300) {
        const double disc = qb * qb - 4.0 * qa * qc;
        if (disc >= 0.0) {
            const double s = std::sqrt(disc);
            const double q = -0.5 * (qb + (qb >= 0.0 ? s : -s));
            double r1 = q / qa, r2 = q != 0.0 ? qc / q : r1;
            if (r1 > r2) std::swap(r1, r2);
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
        const double fb = f(b);
        if (signOf(fb) != s0) {
            // Bracket [a, b]: fa has sign s0, fb the other. Illinois regula falsi.
            double lo = a, hi = b, flo = fa, fhi = fb;
            int side = 0;
            for (int it = 0; it < 100 && hi - lo > tol; ++it) {
                double m = (flo * hi - fhi * lo) / (flo - fhi);
                if (!(m > lo && m < hi)) m = 0.5 * (lo + hi);
                const double fm = f(m);
                if (signOf(fm) == s0) {
                    lo = m; flo = fm;
                    if (side == -1) fhi *= 0.5;
                    side = -1;
                } else {
                    hi = m; fhi = fm;
                    if (side == 1) flo *= 0.5;
                    side = 1;
                }
            }
            root = hi; // first point known to be on the far side
            return true;
        }
        a = b;
        fa = fb;
    }
    return false;
}

template <typename BuildT>
class Marcher {
public:
    using GridT = nanovdb::NanoGrid<BuildT>;
    using AccT = nanovdb::DefaultReadAccessor<BuildT>;
    using LeafT = typename GridT::TreeType::LeafNodeType;
    using LowerT = typename GridT::TreeType::Node1;

    /// quantVoxels: worst-case error of the stored distances (voxels).
    Marcher(const GridT& grid, double quantVoxels)
        : mGrid(grid), mAcc(grid.getAccessor()), mInvVs(1.0 / grid.voxelSize()[0]), mQuant(quantVoxels) {}

    const GridT& grid() const { return mGrid; }

    /// True if no cell touching this leaf can hold a zero for a ray of sign s0: all
    /// its values keep that sign at least kMinLeapValueVoxels from zero (the leaf's
    /// stored min/max; grids written without statistics have min = max = 0 and are
    /// never leapt this way).
    bool leafIsClear(const LeafT& leaf, int s0) const {
        return s0 > 0 ? double(leaf.minimum()) * mInvVs >= kMinLeapValueVoxels
                      : double(leaf.maximum()) * mInvVs <= -kMinLeapValueVoxels;
    }

    /// Stored distance at a voxel, in voxels.
    double value(const nanovdb::Coord& c) const { return double(mAcc.getValue(c)) * mInvVs; }

    /// The 8 cell corners from c to c + (1,1,1), in voxels.
    void fetchCell(const nanovdb::Coord& c, double v[8]) const {
        const LeafT* leaf = mAcc.probeLeaf(c);
        if (leaf && (c[0] & 7) != 7 && (c[1] & 7) != 7 && (c[2] & 7) != 7) {
            const uint32_t o = LeafT::CoordToOffset(c);
            constexpr uint32_t X = 64, Y = 8, Z = 1;
            const uint32_t off[8] = {o, o + Z, o + Y, o + Y + Z, o + X, o + X + Z, o + X + Y, o + X + Y + Z};
            for (int i = 0; i < 8; ++i) v[i] = double(leaf->getValue(off[i])) * mInvVs;
            return;
        }
        for (int i = 0; i < 8; ++i)
            v[i] = value(c.offsetBy((i >> 2) & 1, (i >> 1) & 1, i & 1));
    }

    /// Trilinearly interpolated distance (voxels) at an index-space point.
    double sample(const Vec3d& p) const {
        const double fx = std::floor(p[0]), fy = std::floor(p[1]), fz = std::floor(p[2]);
        double c[8];
        fetchCell(nanovdb::Coord(int(fx), int(fy), int(fz)), c);
        return trilinear(c, p[0] - fx, p[1] - fy, p[2] - fz);
    }

    /// Finds the first zero crossing of the trilinear field on [t0, t1] (world t).
    /// startSign 0: taken from the field at t0. `log`: prints every step.
    bool march(const Vec3d& o, const Vec3d& d, double t0, double t1, int startSign, MarchHit& hit,
               std::ostream* log = nullptr) const {
        const double perVoxel = 1.0 / d.length(); // world t per voxel along the ray
        const double nudge = kFaceNudgeVoxels * perVoxel;
        const InvDir id(d);
        int s0 = startSign;
        if (s0 == 0) s0 = signOf(sample(o + d * t0));
        double t = t0;
        for (long it = 0; t <= t1 && it < kMaxMarchIterations; ++it) {
            const Vec3d p = o + d * t;
            const nanovdb::Coord ijk(int(std::floor(p[0])), int(std::floor(p[1])), int(std::floor(p[2])));
            const LeafT* leaf = mAcc.probeLeaf(ijk);
            if (!leaf) {
                const double tv = value(ijk); // also caches the lower node, if any
                if (std::abs(tv) >= kMinLeapValueVoxels && signOf(tv) == s0) {
                    const LowerT* lower = mAcc.template getNode<1>();
                    if (lower && (ijk & ~int(LowerT::MASK)) == lower->origin()) {
                        const double tn = leapLower(*lower, o, d, id, t, t1, s0, nudge);
                        if (log) *log << "  leap  t=" << t << " through lower node " << lower->origin()[0] << ","
                                      << lower->origin()[1] << "," << lower->origin()[2] << " -> t=" << tn << "\n";
                        t = tn;
                        continue;
                    }
                    struct NoRay {} ray;
                    const int dim = int(mAcc.getDim(ijk, ray));
                    const nanovdb::Coord lo(ijk[0] & ~(dim - 1), ijk[1] & ~(dim - 1), ijk[2] & ~(dim - 1));
                    const Vec3d blo(lo[0], lo[1], lo[2]);
                    const double te = boxExit(o, d, id, blo, blo + Vec3d(dim));
                    if (log) *log << "  leap  t=" << t << " node dim " << dim << " at " << lo[0] << "," << lo[1] << ","
                                  << lo[2] << " value " << tv << " vox -> t=" << te << "\n";
                    t = std::max(te, t) + nudge;
                    continue;
                }
            } else if (leafIsClear(*leaf, s0)) {
                // A leaf of the outer band (or deep inside): leap it like a tile.
                const Vec3d blo(leaf->origin()[0], leaf->origin()[1], leaf->origin()[2]);
                const double te = boxExit(o, d, id, blo, blo + Vec3d(8.0));
                if (log) *log << "  leap  t=" << t << " clear leaf at " << leaf->origin()[0] << "," << leaf->origin()[1]
                              << "," << leaf->origin()[2] << " -> t=" << te << "\n";
                t = std::max(te, t) + nudge;
                continue;
            } else {
                const nanovdb::Coord v(int(std::floor(p[0] + 0.5)), int(std::floor(p[1] + 0.5)), int(std::floor(p[2] + 0.5)));
                // The nearest voxel is usually in the same leaf: read it there, no tree walk.
                const double dv = (v & ~int(LeafT::MASK)) == leaf->origin() ? double(leaf->getValue(v)) * mInvVs : value(v);
                const double a = signOf(dv) == s0 ? std::abs(dv) - 2.0 * mQuant : -1.0;
                if (a * a > 0.75 + 1e-12 && a > 0.0) {
                    const Vec3d pv = p - Vec3d(v[0], v[1], v[2]);
                    const double s = std::sqrt(a * a - 0.75) - pv.length() - kStepMarginVoxels;
                    if (s >= kMinSphereStepVoxels) {
                        if (log) *log << "  step  t=" << t << " voxel " << v[0] << "," << v[1] << "," << v[2] << " d=" << dv
                                      << " vox -> +" << s << " vox\n";
                        t += s * perVoxel;
                        continue;
                    }
                }
            }
            // Cell mode: corner sign test first, cubic only on a sign change.
            double c[8];
            fetchCell(ijk, c);
            const Vec3d lo(ijk[0], ijk[1], ijk[2]);
            const double te = std::max(boxExit(o, d, id, lo, lo + Vec3d(1.0)), t);
            bool mixed = false;
            for (int i = 0; i < 8; ++i) mixed |= signOf(c[i]) != s0;
            if (log) *log << "  cell  t=" << t << " " << ijk[0] << "," << ijk[1] << "," << ijk[2]
                          << (mixed ? " sign change" : " one sign") << " -> t=" << te << "\n";
            if (mixed) {
                double A, B, C, D;
                cubic(c, p - lo, d, A, B, C, D);
                if (signOf(D) != s0) { // crossed within a face nudge: hit here
                    hit = {t, p, s0};
                    return true;
                }
                double root;
                if (firstRoot(A, B, C, D, te - t, s0, kRootTolVoxels * perVoxel, root)) {
                    hit = {t + root, o + d * (t + root), s0};
                    if (log) *log << "  hit   t=" << hit.t << " field there " << sample(hit.ijk) << " vox\n";
                    return true;
                }
            }
            t = te + nudge;
        }
        return false;
    }

    /// Field value and the six samples one voxel apart along each axis (voxels):
    /// the paper's Equation 1 stencil. The 7 trilinear samples share 32 lattice
    /// values (a 4x4x4 block less its edges and corners), fetched once.
    void stencil(const Vec3d& p, double& f0, double fm[3], double fp[3]) const {
        const double fx = std::floor(p[0]), fy = std::floor(p[1]), fz = std::floor(p[2]);
        const nanovdb::Coord c{int(fx), int(fy), int(fz)};
        double V[4][4][4]; // [x + 1][y + 1][z + 1] relative to c
        const LeafT* leaf = mAcc.probeLeaf(c);
        const bool inLeaf = leaf && (c[0] & 7) >= 1 && (c[0] & 7) <= 5 && (c[1] & 7) >= 1 && (c[1] & 7) <= 5 &&
                            (c[2] & 7) >= 1 && (c[2] & 7) <= 5;
        auto get = [&](int x, int y, int z) {
            const nanovdb::Coord q = c.offsetBy(x, y, z);
            V[x + 1][y + 1][z + 1] = double(inLeaf ? leaf->getValue(q) : mAcc.getValue(q)) * mInvVs;
        };
        for (int x = 0; x < 2; ++x)
            for (int y = 0; y < 2; ++y)
                for (int z = 0; z < 2; ++z) get(x, y, z);
        for (int e : {-1, 2})
            for (int u = 0; u < 2; ++u)
                for (int w = 0; w < 2; ++w) {
                    get(e, u, w);
                    get(u, e, w);
                    get(u, w, e);
                }
        const double ax = p[0] - fx, ay = p[1] - fy, az = p[2] - fz;
        auto tri = [&](int ox, int oy, int oz) {
            double cc[8];
            for (int i = 0; i < 8; ++i) cc[i] = V[ox + 1 + ((i >> 2) & 1)][oy + 1 + ((i >> 1) & 1)][oz + 1 + (i & 1)];
            return trilinear(cc, ax, ay, az);
        };
        f0 = tri(0, 0, 0);
        fm[0] = tri(-1, 0, 0); fp[0] = tri(1, 0, 0);
        fm[1] = tri(0, -1, 0); fp[1] = tri(0, 1, 0);
        fm[2] = tri(0, 0, -1); fp[2] = tri(0, 0, 1);
    }

private:
    static constexpr double kRootTolVoxels = 1e-6; // == kRootToleranceVoxels (renderer.h)

    /// 3D DDA over the 16^3 child slots (8^3 voxels each) of one lower node, from t
    /// to the first slot that holds a leaf that is not clear or an unsafe tile, or
    /// out of the node.
    /// Costs a bit test per 8 voxels instead of a tree lookup.
    double leapLower(const LowerT& node, const Vec3d& o, const Vec3d& d, const InvDir& id, double t, double t1,
                     int s0, double nudge) const {
        const nanovdb::Coord org = node.origin();
        const Vec3d p = o + d * t;
        int s[3], step[3];
        double tMax[3], tDelta[3];
        for (int a = 0; a < 3; ++a) {
            s[a] = std::max(0, std::min(15, int(std::floor((p[a] - org[a]) / 8.0))));
            if (d[a] > 0.0) {
                step[a] = 1;
                tMax[a] = (org[a] + 8.0 * (s[a] + 1) - o[a]) * id.inv[a];
                tDelta[a] = 8.0 * id.inv[a];
            } else if (d[a] < 0.0) {
                step[a] = -1;
                tMax[a] = (org[a] + 8.0 * s[a] - o[a]) * id.inv[a];
                tDelta[a] = -8.0 * id.inv[a];
            } else {
                step[a] = 0;
                tMax[a] = std::numeric_limits<double>::infinity();
                tDelta[a] = 0.0;
            }
        }
        const auto* data = node.data();
        double tEntry = t;
        for (int guard = 0; guard < 64; ++guard) {
            const uint32_t n = (uint32_t(s[0]) << 8) | (uint32_t(s[1]) << 4) | uint32_t(s[2]);
            if (data->isChild(n)) {
                if (!leafIsClear(*data->getChild(n), s0)) return std::max(tEntry + nudge, t);
            } else {
                const double v = double(data->getValue(n));
                if (!(signOf(v) == s0 && std::abs(v) * mInvVs >= kMinLeapValueVoxels)) return std::max(tEntry + nudge, t);
            }
            const int a = tMax[0] < tMax[1] ? (tMax[0] < tMax[2] ? 0 : 2) : (tMax[1] < tMax[2] ? 1 : 2);
            tEntry = tMax[a];
            if (tEntry > t1) return tEntry;
            s[a] += step[a];
            if (s[a] < 0 || s[a] > 15) return tEntry + nudge;
            tMax[a] += tDelta[a];
        }
        return std::max(tEntry + nudge, t);
    }

    /// Coefficients of the trilinear field along q(t) = a + t d inside the unit cell.
    static void cubic(const double c[8], const Vec3d& a, const Vec3d& d, double& A, double& B, double& C, double& D) {
        A = B = C = D = 0.0;
        for (int i = 0; i < 8; ++i) {
            const int bx = (i >> 2) & 1, by = (i >> 1) & 1, bz = i & 1;
            const double ax = bx ? a[0] : 1.0 - a[0], dx = bx ? d[0] : -d[0];
            const double ay = by ? a[1] : 1.0 - a[1], dy = by ? d[1] : -d[1];
            const double az = bz ? a[2] : 1.0 - a[2], dz = bz ? d[2] : -d[2];
            D += c[i] * ax * ay * az;
            C += c[i] * (dx * ay * az + ax * dy * az + ax * ay * dz);
            B += c[i] * (dx * dy * az + dx * ay * dz + ax * dy * dz);
            A += c[i] * dx * dy * dz;
        }
    }

    const GridT& mGrid;
    AccT mAcc;
    double mInvVs;
    double mQuant;
};

} // namespace dmap::detail
