// growth_search.h: the refinement step of the irregular-hit normal fallback
// (docs/rendering.md): the direction along which the field grows fastest.
// Shared by the renderer (renderer.cpp, growthFallback) and the test suite's
// edge normal probe, so that the probe measures the renderer's own search.
#pragma once

#include "core/base/math.h"

#include <cmath>

namespace dmap {

/// From unit direction n, whose growth is bestGrowth, a pattern search for the
/// direction of largest growth(direction) (growth takes any non-zero vector): steps
/// of 8, 4, 2, 1 and 0.5 degrees about n, up to 4 moves per step, each to the best
/// improving of 4 tangent directions tried in order. Returns the unit direction;
/// bestGrowth becomes its growth.
template <class Growth>
Vec3d refineFastestGrowth(Vec3d n, double& bestGrowth, const Growth& growth) {
    for (const double deg : {8.0, 4.0, 2.0, 1.0, 0.5}) {
        const double c = std::cos(deg * M_PI / 180.0), s = std::sin(deg * M_PI / 180.0);
        for (int moves = 0; moves < 4; ++moves) {
            Vec3d u = std::abs(n[0]) < 0.9 ? Vec3d(1, 0, 0).cross(n) : Vec3d(0, 1, 0).cross(n);
            u.normalize();
            const Vec3d v = n.cross(u);
            bool moved = false;
            for (const Vec3d& dir : {u, -u, v, -v}) {
                const Vec3d cand = n * c + dir * s;
                const double gr = growth(cand);
                if (gr > bestGrowth) {
                    bestGrowth = gr;
                    n = cand.unit();
                    moved = true;
                }
            }
            if (!moved) break;
        }
    }
    return n;
}

} // namespace dmap
