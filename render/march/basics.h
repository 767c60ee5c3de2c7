// render/march/basics.h: what every part of the ray marcher shares: its
// tolerances, the hit record, and the ray-box arithmetic in index space.
#pragma once

#if !defined(__SSE2__)
#error "dmap's renderer needs SSE2 (x86-64)"
#endif

#include "core/base/math.h"

#include <algorithm>
#include <cmath>
#include <limits>

/// Forces inlining of the per-cell work into the loops that call it once per
/// cell (GCC's heuristics keep these calls out of line: their bodies are large).
#define DMAP_HOT inline __attribute__((always_inline))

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
/// cheaper on the hot path than std::floor, which has no single instruction
/// before SSE4.1.
inline int ifloor(double x) {
    const int i = int(x);
    return i - (double(i) > x);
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
        // d[a] == +0 or -0: the ray never leaves through this axis.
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

} // namespace dmap::detail
