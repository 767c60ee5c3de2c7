// shapes.h: analytic shapes with exact signed Euclidean distance.
//
// Every distance is in world units, negative inside, positive outside (OpenVDB's
// sign; the 1998 paper uses the opposite). distance() is exact (1-Lipschitz, equal
// to the distance to the closest surface point), which the narrow-band sampler
// relies on to skip whole blocks. normal() is the unit outward gradient of the
// distance, the exact surface normal on the surface.
#pragma once

#include "core/base/math.h"

#include <algorithm>
#include <array>
#include <limits>
#include <utility>
#include <string>
#include <variant>

namespace dmap {

struct Sphere {
    Vec3d center{0.0};
    double radius = 1.0; ///< world units, > 0
};

/// Ring torus: the points at distance minorRadius from a circle of majorRadius.
struct Torus {
    Vec3d center{0.0};
    double majorRadius = 2.0; ///< world units, > minorRadius
    double minorRadius = 1.0; ///< world units, > 0
    Vec3d axis{0.0, 1.0, 0.0}; ///< normal of the circle's plane; any length > 0
};

/// Box of full edge lengths `size`, rotated about its centre by rotationDeg
/// (degrees about x, then y, then z).
struct Box {
    Vec3d center{0.0};
    Vec3d size{1.0};
    Vec3d rotationDeg{0.0};
};

/// Regular tetrahedron with the given edge length, centroid at `center`, rotated
/// like Box. Unrotated, its vertices are edge/(2*sqrt(2)) * (1,1,1), (1,-1,-1),
/// (-1,1,-1), (-1,-1,1).
struct Tetrahedron {
    Vec3d center{0.0};
    double edge = 1.0;
    Vec3d rotationDeg{0.0};
};

using ShapeParams = std::variant<Sphere, Torus, Box, Tetrahedron>;

/// Rotation matrix for rotationDeg applied about x, then y, then z: R = Rz*Ry*Rx.
Mat3d rotationXYZ(const Vec3d& rotationDeg);

/// An analytic shape prepared for evaluation. Construction validates the
/// parameters and throws UserError naming the bad one and its valid range.
class AnalyticSdf {
public:
    explicit AnalyticSdf(const ShapeParams& params);

    /// Exact signed distance in world units.
    double distance(const Vec3d& p) const;
    double operator()(const Vec3d& p) const { return distance(p); }
    /// distance() at the n points (x, y, (k0 + i) * vs), i = 0..n-1 (a row of voxel
    /// centres along z, bit-identical to calling distance() on each); one dispatch.
    void distanceRowZ(double x, double y, int k0, double vs, int n, double* out) const;
    /// Unit outward gradient of distance() at p (exact surface normal on the surface).
    Vec3d normal(const Vec3d& p) const;
    /// Tight world-space bounding box of the solid.
    BBoxd bounds() const { return mBounds; }
    /// Surface area in world units squared (for memory estimates).
    double surfaceArea() const;
    /// Short human description, e.g. "sphere radius 30 at (32, 32, 32)".
    std::string describe() const;
    const ShapeParams& params() const { return mParams; }

private:
    template <int Kind> double distanceK(const Vec3d& p) const;

    ShapeParams mParams;
    int mKind = 0;
    Mat3d mLocalToWorld = Mat3d::identity(); // rotation
    Mat3d mWorldToLocal = Mat3d::identity();
    Vec3d mHalf{0.0};                  // box half sizes
    Vec3d mAxis{0.0, 1.0, 0.0};        // torus unit axis
    std::array<Vec3d, 4> mVerts{};     // tetrahedron vertices, local frame
    std::array<Vec3d, 4> mFaceN{};     // tetrahedron outward unit face normals, local
    double mInradius = 0.0;            // tetrahedron
    BBoxd mBounds;
};

/// Closest point on triangle (a, b, c) to p: Ericson's Voronoi regions, in double; a
/// zero-area triangle gives the nearest point of its edges. Inline: the mesh band
/// engine calls it hundreds of millions of times.
[[gnu::always_inline]] inline Vec3d closestPointOnTriangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    // Ericson, Real-Time Collision Detection, 5.1.5: Voronoi regions of the triangle.
    const Vec3d ab = b - a, ac = c - a, ap = p - a;
    Vec3d q;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0 && d2 <= 0) {
        q = a;
    } else {
        const Vec3d bp = p - b;
        const double d3 = ab.dot(bp), d4 = ac.dot(bp);
        if (d3 >= 0 && d4 <= d3) {
            q = b;
        } else {
            const double vc = d1 * d4 - d3 * d2;
            if (vc <= 0 && d1 >= 0 && d3 <= 0) {
                q = a + ab * (d1 / (d1 - d3));
            } else {
                const Vec3d cp = p - c;
                const double d5 = ab.dot(cp), d6 = ac.dot(cp);
                if (d6 >= 0 && d5 <= d6) {
                    q = c;
                } else {
                    const double vb = d5 * d2 - d1 * d6;
                    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
                        q = a + ac * (d2 / (d2 - d6));
                    } else {
                        const double va = d3 * d6 - d5 * d4;
                        if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
                            q = b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
                        } else if (const double sum = va + vb + vc; sum > 0.0) {
                            q = a + ab * (vb / sum) + ac * (vc / sum);
                        } else {
                            // Zero-area triangle reaching the face branch: nearest edge point.
                            double best = std::numeric_limits<double>::infinity();
                            for (const auto& [u, w] : {std::pair(a, b), std::pair(b, c), std::pair(c, a)}) {
                                const Vec3d e = w - u;
                                const double l2 = e.lengthSqr();
                                const double t = l2 > 0.0 ? std::clamp((p - u).dot(e) / l2, 0.0, 1.0) : 0.0;
                                const Vec3d x = u + e * t;
                                if ((p - x).lengthSqr() < best) { best = (p - x).lengthSqr(); q = x; }
                            }
                        }
                    }
                }
            }
        }
    }
    return q;
}

/// Exact Euclidean distance from p to triangle (a, b, c); also returns the closest point.
double pointTriangleDistance(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c,
                             Vec3d* closest = nullptr);
/// The same, squared (no square root).
[[gnu::always_inline]] inline double pointTriangleDistanceSquared(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    return (p - closestPointOnTriangle(p, a, b, c)).lengthSqr();
}

} // namespace dmap
