// Narrow-band sampling: exact values, complete band, inside/outside anywhere,
// determinism, cost that grows with area, stiff and extreme cases.
#include "core/base/errors.h"
#include "core/levelset/error_metrics.h"
#include "core/levelset/narrowband.h"

#include <doctest/doctest.h>

#include <cmath>

using namespace dmap;

namespace {

struct BandCheck {
    uint64_t active = 0, expectedActive = 0, wrong = 0;
    double maxErrVoxels = 0;
};

/// Visits every voxel of the padded bounding box (small grids only) and checks
/// state and value against the exact distance.
BandCheck checkDense(const openvdb::FloatGrid& g, const AnalyticSdf& s, double vs, double w) {
    BandCheck c;
    const double band = w * vs;
    const BBoxd b = s.bounds();
    auto acc = g.getConstAccessor();
    const int pad = int(std::ceil(w)) + 2;
    for (int i = int(std::floor(b.min()[0] / vs)) - pad; i <= int(std::ceil(b.max()[0] / vs)) + pad; ++i)
        for (int j = int(std::floor(b.min()[1] / vs)) - pad; j <= int(std::ceil(b.max()[1] / vs)) + pad; ++j)
            for (int k = int(std::floor(b.min()[2] / vs)) - pad; k <= int(std::ceil(b.max()[2] / vs)) + pad; ++k) {
                const openvdb::Coord ijk(i, j, k);
                const double d = s.distance(Vec3d(i * vs, j * vs, k * vs));
                const bool in = std::abs(d) < band;
                c.expectedActive += in;
                const bool on = acc.isValueOn(ijk);
                c.active += on;
                const float v = acc.getValue(ijk);
                if (on != in) ++c.wrong;
                else if (in) {
                    if (v != float(d)) ++c.wrong;
                    c.maxErrVoxels = std::max(c.maxErrVoxels, std::abs(double(v) - d) / vs);
                } else if (v != (d < 0 ? -float(band) : float(band))) {
                    ++c.wrong;
                }
            }
    return c;
}

bool identicalTrees(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b) {
    if (a.tree().leafCount() != b.tree().leafCount()) return false;
    if (a.activeVoxelCount() != b.activeVoxelCount()) return false;
    auto ia = a.tree().cbeginLeaf();
    auto ib = b.tree().cbeginLeaf();
    for (; ia && ib; ++ia, ++ib) {
        if (ia->origin() != ib->origin() || ia->getValueMask() != ib->getValueMask()) return false;
        for (openvdb::Index n = 0; n < 512; ++n)
            if (ia->getValue(n) != ib->getValue(n)) return false;
    }
    // Tiles: compare by walking the value-off tiles' count and values.
    uint64_t ta = 0, tb = 0;
    double sa = 0, sb = 0;
    for (auto it = a.tree().cbeginValueAll(); it; ++it)
        if (!it.isVoxelValue()) ++ta, sa += *it * double(it.getVoxelCount());
    for (auto it = b.tree().cbeginValueAll(); it; ++it)
        if (!it.isVoxelValue()) ++tb, sb += *it * double(it.getVoxelCount());
    return ta == tb && sa == sb;
}

} // namespace

TEST_CASE("sphere band: every voxel within the band is active and exact to float rounding") {
    openvdb::initialize();
    AnalyticSdf s(Sphere{Vec3d(3.3, -2.1, 0.7), 10.0});
    BandStats st;
    auto g = sampleNarrowBand(s, 1.0, 3.0, true, &st);
    CHECK(g->getGridClass() == openvdb::GRID_LEVEL_SET);
    CHECK(g->background() == 3.0f);
    CHECK(g->voxelSize()[0] == 1.0);
    const BandCheck c = checkDense(*g, s, 1.0, 3.0);
    CHECK(c.wrong == 0);
    CHECK(c.active == c.expectedActive);
    CHECK(c.active == g->activeVoxelCount());
    CHECK(st.activeVoxels == g->activeVoxelCount());
    CHECK(c.maxErrVoxels <= std::ldexp(1.0, -24) * 3.0);
    // Inside/outside is right anywhere: deep inside reads -background.
    CHECK(g->tree().getValue(openvdb::Coord(3, -2, 1)) == -3.0f);
    CHECK(g->tree().getValue(openvdb::Coord(100, 0, 0)) == 3.0f);
}

TEST_CASE("boxes, tori and tetrahedra: complete, exact bands at odd voxel sizes") {
    const ShapeParams shapes[] = {Box{Vec3d(1, 2, 3), Vec3d(20, 14, 9), Vec3d(45, 45, 0)},
                                  Torus{Vec3d(0.0), 12.0, 4.0, Vec3d(1, 1, 0)},
                                  Tetrahedron{Vec3d(5.0), 30.0, Vec3d(45, 45, 0)}};
    for (const auto& p : shapes) {
        AnalyticSdf s(p);
        for (double vs : {0.7, 1.3}) {
            auto g = sampleNarrowBand(s, vs, 2.5);
            const BandCheck c = checkDense(*g, s, vs, 2.5);
            CHECK(c.wrong == 0);
            CHECK(c.active == g->activeVoxelCount());
            CHECK(c.active > 1000);
        }
    }
}

TEST_CASE("serial and threaded builds give identical grids") {
    AnalyticSdf s(Torus{Vec3d(0.3, 0.2, 0.1), 40.0, 9.0, Vec3d(0, 1, 1)});
    auto a = sampleNarrowBand(s, 0.5, 3.0, false);
    auto b = sampleNarrowBand(s, 0.5, 3.0, true);
    CHECK(a->activeVoxelCount() > 100000);
    CHECK(identicalTrees(*a, *b));
}

TEST_CASE("cost grows with surface area, not volume") {
    BandStats s1, s2;
    sampleNarrowBand(AnalyticSdf(Sphere{Vec3d(0.0), 100.0}), 1.0, 3.0, true, &s1);
    sampleNarrowBand(AnalyticSdf(Sphere{Vec3d(0.0), 200.0}), 1.0, 3.0, true, &s2);
    const double activeRatio = double(s2.activeVoxels) / double(s1.activeVoxels);
    const double evalRatio = double(s2.evaluations) / double(s1.evaluations);
    CHECK(activeRatio == doctest::Approx(4.0).epsilon(0.05));
    CHECK(evalRatio > 3.0);
    CHECK(evalRatio < 5.0);
    // Far fewer evaluations than voxels in the bounding box (400^3 = 6.4e7).
    CHECK(double(s2.evaluations) < 0.2 * 400.0 * 400.0 * 400.0);
}

TEST_CASE("stiff cases: tiny spheres, thin torus tube, half-widths 1 and 20") {
    for (double r : {0.5, 1.0, 1.5}) {
        CAPTURE(r);
        AnalyticSdf s(Sphere{Vec3d(0.0), r}); // centred on a voxel centre
        BandStats st;
        auto g = sampleNarrowBand(s, 1.0, 3.0, true, &st);
        CHECK(st.insideVoxels >= 1);
        const BandCheck c = checkDense(*g, s, 1.0, 3.0);
        CHECK(c.wrong == 0);
        CHECK(g->tree().getValue(openvdb::Coord(0)) == float(-r));
    }
    {
        AnalyticSdf t(Torus{Vec3d(0.0), 8.0, 0.5, Vec3d(0, 0, 1)});
        BandStats st;
        auto g = sampleNarrowBand(t, 1.0, 3.0, true, &st);
        CHECK(st.insideVoxels > 0);
        CHECK(checkDense(*g, t, 1.0, 3.0).wrong == 0);
    }
    for (double w : {1.0, 20.0}) {
        AnalyticSdf s(Sphere{Vec3d(0.25), 12.0});
        auto g = sampleNarrowBand(s, 1.0, w);
        CHECK(g->background() == float(w));
        const BandCheck c = checkDense(*g, s, 1.0, w);
        CHECK(c.wrong == 0);
        CHECK(c.active > 0);
    }
}

TEST_CASE("extreme voxel sizes and far-away objects keep float-rounding accuracy") {
    struct Case { Vec3d center; double radius, vs; };
    const Case cases[] = {{Vec3d(0.001), 0.002, 1e-4}, {Vec3d(5e4), 2e4, 1e3}, {Vec3d(1e5, -1e5, 1e5), 20.0, 1.0}};
    for (const auto& k : cases) {
        AnalyticSdf s(Sphere{k.center, k.radius});
        auto g = sampleNarrowBand(s, k.vs, 3.0);
        const BandCheck c = checkDense(*g, s, k.vs, 3.0);
        CHECK(c.wrong == 0);
        CHECK(c.active > 100);
        CHECK(c.maxErrVoxels <= std::ldexp(1.0, -24) * 3.0);
    }
}

TEST_CASE("a shape that contains no voxel centre gives an empty grid") {
    AnalyticSdf s(Sphere{Vec3d(0.5, 0.5, 0.5), 0.2}); // between voxel centres
    BandStats st;
    auto g = sampleNarrowBand(s, 1.0, 3.0, true, &st);
    CHECK(st.insideVoxels == 0);
    CHECK(g->activeVoxelCount() == 0);
    CHECK(g->tree().empty());
}

TEST_CASE("invalid requests are refused before any allocation") {
    AnalyticSdf s(Sphere{Vec3d(0.0), 1.0});
    CHECK_THROWS_WITH_AS(sampleNarrowBand(s, 0.0, 3.0), doctest::Contains("voxel size"), UserError);
    CHECK_THROWS_AS(sampleNarrowBand(s, std::nan(""), 3.0), UserError);
    CHECK_THROWS_WITH_AS(sampleNarrowBand(s, 1.0, 0.1), doctest::Contains("half-width"), UserError);
    CHECK_THROWS_AS(sampleNarrowBand(s, 1.0, 1000.0), UserError);
    CHECK_THROWS_WITH_AS(sampleNarrowBand(AnalyticSdf(Sphere{Vec3d(0.0), 1e6}), 1.0, 3.0),
                         doctest::Contains("memory"), ResourceError);
    CHECK_THROWS_WITH_AS(sampleNarrowBand(AnalyticSdf(Sphere{Vec3d(1e12), 1.0}), 1.0, 3.0),
                         doctest::Contains("index coordinates"), UserError);
}

TEST_CASE("the error measured while sampling equals an independent measurement") {
    AnalyticSdf s(Box{Vec3d(0.1), Vec3d(30.0), Vec3d(45, 45, 0)});
    for (bool half : {false, true}) {
        BandStats st;
        auto g = sampleNarrowBand(s, 0.9, 3.0, true, &st, half);
        const ErrorStats e = measureGridError(*g, half ? Encoding::Half : Encoding::Float,
                                              [&](const Vec3d& p) { return s.distance(p); });
        CHECK(e.samples == st.activeVoxels);
        CHECK(st.maxErrorVoxels == doctest::Approx(e.maxAbsVoxels).epsilon(1e-12));
        CHECK(st.meanErrorVoxels == doctest::Approx(e.meanAbsVoxels).epsilon(1e-9));
        CHECK(st.maxErrorVoxels > 0.0);
        CHECK(st.maxErrorVoxels <= errorBoundVoxels(half ? Encoding::Half : Encoding::Float, 3.0, 0.9));
    }
}
