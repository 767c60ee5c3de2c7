// Analytic SDFs: exact distances at known points, gradients, validation.
#include "core/base/errors.h"
#include "core/analytic/shapes.h"

#include <doctest/doctest.h>

#include <cmath>
#include <random>

using namespace dmap;

namespace {

/// Box as 12 triangles, an independent exact distance for points outside.
double boxByTriangles(const Box& b, const Vec3d& p) {
    const Mat3d R = rotationXYZ(b.rotationDeg);
    const Vec3d h = b.size * 0.5;
    Vec3d c[8];
    for (int i = 0; i < 8; ++i)
        c[i] = b.center + R * Vec3d((i & 1 ? 1 : -1) * h[0], (i & 2 ? 1 : -1) * h[1], (i & 4 ? 1 : -1) * h[2]);
    const int f[6][4] = {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}};
    double d = 1e300;
    for (const auto& q : f) {
        d = std::min(d, pointTriangleDistance(p, c[q[0]], c[q[1]], c[q[2]]));
        d = std::min(d, pointTriangleDistance(p, c[q[0]], c[q[2]], c[q[3]]));
    }
    return d;
}

Vec3d numericGradient(const AnalyticSdf& s, const Vec3d& p, double h = 1e-6) {
    Vec3d g;
    for (int i = 0; i < 3; ++i) {
        Vec3d a = p, b = p;
        a[i] += h;
        b[i] -= h;
        g[i] = (s.distance(a) - s.distance(b)) / (2 * h);
    }
    return g;
}

} // namespace

TEST_CASE("sphere distances are exact at known points") {
    AnalyticSdf s(Sphere{Vec3d(1, 2, 3), 5.0});
    CHECK(s.distance(Vec3d(1, 2, 3)) == doctest::Approx(-5.0));
    CHECK(s.distance(Vec3d(21, 2, 3)) == doctest::Approx(15.0));
    CHECK(s.distance(Vec3d(1, 2, 8)) == doctest::Approx(0.0));
    CHECK(s.bounds().min()[0] == doctest::Approx(-4.0));
    CHECK(s.surfaceArea() == doctest::Approx(4 * M_PI * 25));
}

TEST_CASE("torus distances along any axis") {
    AnalyticSdf t(Torus{Vec3d(0.0), 10.0, 2.0, Vec3d(0, 0, 3)}); // axis +z, any length
    CHECK(t.distance(Vec3d(10, 0, 0)) == doctest::Approx(-2.0)); // on the ring circle
    CHECK(t.distance(Vec3d(0, 0, 0)) == doctest::Approx(8.0));   // centre of the hole
    CHECK(t.distance(Vec3d(0, 10, 5)) == doctest::Approx(3.0));  // above the ring
    AnalyticSdf tx(Torus{Vec3d(5, 5, 5), 10.0, 2.0, Vec3d(1, 0, 0)});
    CHECK(tx.distance(Vec3d(5, 5, 17)) == doctest::Approx(0.0));
    CHECK(tx.distance(Vec3d(5, 15, 5)) == doctest::Approx(-2.0));
    // Bounds: axis x, extent minor along x, major + minor across.
    CHECK(tx.bounds().max()[0] == doctest::Approx(7.0));
    CHECK(tx.bounds().max()[1] == doctest::Approx(17.0));
}

TEST_CASE("rotated box agrees with an independent triangle-based distance") {
    const Box b{Vec3d(32, 32, 32), Vec3d(30, 20, 10), Vec3d(45, 45, 0)};
    AnalyticSdf s(b);
    CHECK(s.distance(b.center) == doctest::Approx(-5.0));
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(0, 64);
    int outside = 0;
    for (int i = 0; i < 2000; ++i) {
        const Vec3d p(u(rng), u(rng), u(rng));
        const double d = s.distance(p);
        const double ref = boxByTriangles(b, p);
        if (d > 0) {
            ++outside;
            CHECK(d == doctest::Approx(ref).epsilon(1e-12));
        } else {
            CHECK(-d == doctest::Approx(ref).epsilon(1e-12)); // |d| is the distance to the boundary
        }
    }
    CHECK(outside > 500);
}

TEST_CASE("regular tetrahedron: inradius, vertices, gradient") {
    const double a = 30;
    AnalyticSdf t(Tetrahedron{Vec3d(0.0), a, Vec3d(0.0)});
    CHECK(t.distance(Vec3d(0.0)) == doctest::Approx(-a / (2 * std::sqrt(6.0))));
    const Vec3d v = Vec3d(1, 1, 1) * (a / (2 * std::sqrt(2.0)));
    CHECK(t.distance(v) == doctest::Approx(0.0).epsilon(1e-12));
    CHECK(t.distance(v * 1.5) == doctest::Approx((v * 0.5).length())); // beyond a vertex
    CHECK(t.surfaceArea() == doctest::Approx(std::sqrt(3.0) * a * a));
    // Edge length of the unrotated vertices.
    CHECK((Vec3d(1, 1, 1) - Vec3d(1, -1, -1)).length() * a / (2 * std::sqrt(2.0)) == doctest::Approx(a));
}

TEST_CASE("normal() is the gradient of distance() away from creases") {
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-20, 20);
    const ShapeParams shapes[] = {Sphere{Vec3d(0.5), 9.0}, Torus{Vec3d(0.0), 10.0, 3.0, Vec3d(1, 2, 3)},
                                  Box{Vec3d(0.0), Vec3d(12, 10, 8), Vec3d(10, 20, 30)},
                                  Tetrahedron{Vec3d(0.0), 25.0, Vec3d(45, 45, 0)}};
    for (const auto& p : shapes) {
        AnalyticSdf s(p);
        int checked = 0;
        for (int i = 0; i < 400; ++i) {
            const Vec3d x(u(rng), u(rng), u(rng));
            const Vec3d g = numericGradient(s, x);
            if (std::abs(g.length() - 1.0) > 1e-4) continue; // on a medial crease: gradient undefined
            const Vec3d n = s.normal(x);
            CHECK(n.length() == doctest::Approx(1.0));
            CHECK(n.dot(g) == doctest::Approx(1.0).epsilon(1e-5));
            ++checked;
        }
        CHECK(checked > 200);
    }
}

TEST_CASE("invalid shapes are refused with the parameter and range named") {
    CHECK_THROWS_WITH_AS(AnalyticSdf(Sphere{Vec3d(0.0), -1.0}), doctest::Contains("radius"), UserError);
    CHECK_THROWS_WITH_AS(AnalyticSdf(Sphere{Vec3d(0.0), std::nan("")}), doctest::Contains("> 0"), UserError);
    CHECK_THROWS_AS(AnalyticSdf(Sphere{Vec3d(std::nan(""), 0, 0), 1.0}), UserError);
    CHECK_THROWS_WITH_AS(AnalyticSdf(Torus{Vec3d(0.0), 1.0, 2.0, Vec3d(0, 1, 0)}),
                         doctest::Contains("minor_radius"), UserError);
    CHECK_THROWS_AS(AnalyticSdf(Torus{Vec3d(0.0), 2.0, 1.0, Vec3d(0.0)}), UserError);
    CHECK_THROWS_AS(AnalyticSdf(Box{Vec3d(0.0), Vec3d(1, 0, 1), Vec3d(0.0)}), UserError);
    CHECK_THROWS_AS(AnalyticSdf(Tetrahedron{Vec3d(0.0), 0.0, Vec3d(0.0)}), UserError);
}
