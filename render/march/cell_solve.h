// render/march/cell_solve.h: the trilinear field inside one cell and the first
// zero of its cubic along a ray.
#pragma once

#include "render/march/basics.h"

#include <emmintrin.h>

namespace dmap::detail {

/// Trilinear weights combination, corners indexed (dx << 2) | (dy << 1) | dz.
inline double trilinear(const double c[8], double x, double y, double z) {
    const double c00 = c[0] + (c[4] - c[0]) * x, c01 = c[1] + (c[5] - c[1]) * x;
    const double c10 = c[2] + (c[6] - c[2]) * x, c11 = c[3] + (c[7] - c[3]) * x;
    const double c0 = c00 + (c10 - c00) * y, c1 = c01 + (c11 - c01) * y;
    return c0 + (c1 - c0) * z;
}

/// First parameter in [0, len] where the cubic A t^3 + B t^2 + C t + D leaves the
/// sign s0 (D has sign s0). Splits at the cubic's extrema, so each piece is
/// monotone, then refines the first bracket by safeguarded Newton.
/// fLen: f(len), which the caller has already evaluated (the same expression).
DMAP_HOT bool firstRoot(double A, double B, double C, double D, double len, double fLen, int s0, double tol, double& root) {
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
        // second division and its probe. Otherwise the loop below, same bracket.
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

/// What a ray finds in a cell: no crossing, one at its entry point (within a face
/// nudge of the previous cell), or one inside at firstRoot's root.
enum class Crossing { None, AtEntry, Inside };

/// The first zero of the trilinear field of a cell along the ray q(s) = a + s d,
/// s in [0, len] (world t from the entry; a: the entry point relative to the cell's
/// lower corner; d: the index-space direction per world t). V: the 8 corners
/// (voxels) as z pairs, V[k] = corners (dx, dy, 0) and (dx, dy, 1), k = 2 dx + dy.
/// s0: the ray's sign; tol: root tolerance in world t. Inside: root in (0, len].
DMAP_HOT Crossing cellCrossing(const __m128d V[4], const Vec3d& a, const Vec3d& d, double len, int s0, double tol,
                             double& root) {
    // The field along the ray as ((A s + B) s + C) s + D: the lerps along x (p + q s
    // per (y, z)), along y (m0 + m1 s + m2 s^2 per z), along z, two z lanes at a time.
    const __m128d a0 = _mm_set1_pd(a[0]), a1 = _mm_set1_pd(a[1]), d0 = _mm_set1_pd(d[0]), d1 = _mm_set1_pd(d[1]);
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
    const double C = lo(M1) + u0 * d[2] + u1 * a[2];
    const double B = lo(M2) + u1 * d[2] + u2 * a[2];
    const double A = u2 * d[2];
    if (signOf(D) != s0) return Crossing::AtEntry;
    const double fe = ((A * len + B) * len + C) * len + D;
    {
        // If both ends keep the sign: |df/ds| <= L (per axis the largest corner
        // difference times the direction), so a zero needs |f(0)| + |f(len)| <= L len.
        // L is formed either way and the two tests joined: one branch, as whether a
        // cell is rejected is not predictable.
        const __m128d sign = _mm_set1_pd(-0.0);
        auto vabs = [&](__m128d x) { return _mm_andnot_pd(sign, x); };
        auto hmax = [&](__m128d x) { return std::max(lo(x), hi(x)); };
        const double gx = hmax(_mm_max_pd(vabs(E0), vabs(E1)));
        const double gy = hmax(_mm_max_pd(vabs(_mm_sub_pd(V[1], V[0])), vabs(_mm_sub_pd(V[3], V[2]))));
        const __m128d z01 = _mm_unpacklo_pd(V[0], V[1]), z11 = _mm_unpackhi_pd(V[0], V[1]); // (v0, v2), (v1, v3)
        const __m128d z23 = _mm_unpacklo_pd(V[2], V[3]), z33 = _mm_unpackhi_pd(V[2], V[3]); // (v4, v6), (v5, v7)
        const double gz = hmax(_mm_max_pd(vabs(_mm_sub_pd(z11, z01)), vabs(_mm_sub_pd(z33, z23))));
        const double L = gx * std::abs(d[0]) + gy * std::abs(d[1]) + gz * std::abs(d[2]);
        const bool sameSign = signOf(fe) == s0, bounded = std::abs(D) + std::abs(fe) > L * len * (1.0 + 1e-12);
        if (sameSign & bounded) return Crossing::None;
    }
    return firstRoot(A, B, C, D, len, fe, s0, tol, root) ? Crossing::Inside : Crossing::None;
}

} // namespace dmap::detail
