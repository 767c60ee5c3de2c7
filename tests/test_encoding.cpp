// Encodings: measured errors lie within the documented bounds, and are not zero
// where the encoding is lossy (so the measurement itself is exercised).
#include "core/grid/encoding.h"
#include "core/levelset/error_metrics.h"
#include "core/base/errors.h"
#include "core/levelset/nano.h"
#include "core/levelset/narrowband.h"

#include <doctest/doctest.h>

#include <nanovdb/NanoVDB.h>

using namespace dmap;

TEST_CASE("bounds follow the stated formulas") {
    CHECK(errorBoundVoxels(Encoding::Float, 3.0, 1.0) == doctest::Approx(3.0 / 16777216.0));
    CHECK(errorBoundVoxels(Encoding::Fp8, 3.0, 1.0) == doctest::Approx(3.0 / 255.0).epsilon(1e-5));
    CHECK(errorBoundVoxels(Encoding::Fp16, 3.0, 1.0) == doctest::Approx(3.0 / 65535.0).epsilon(1e-5));
    CHECK(errorBoundVoxels(Encoding::Half, 3.0, 1.0) == doctest::Approx(3.0 / 2048.0).epsilon(1e-4));
    CHECK((parseEncoding("fp8") == Encoding::Fp8));
    CHECK_THROWS_WITH_AS(parseEncoding("int8"), doctest::Contains("valid encodings"), UserError);
    CHECK_THROWS_AS(checkEncodingRange(Encoding::Half, 1e5), UserError);
    CHECK_NOTHROW(checkEncodingRange(Encoding::Float, 1e30));
}

TEST_CASE("measured error of every encoding is within its bound") {
    openvdb::initialize();
    for (double vs : {1.0, 1e-4, 1e3}) {
        CAPTURE(vs);
        AnalyticSdf s(Sphere{Vec3d(7.3 * vs), 17.0 * vs});
        auto g = sampleNarrowBand(s, vs, 3.0);
        auto exact = [&](const Vec3d& p) { return s.distance(p); };
        const ErrorStats f = measureGridError(*g, Encoding::Float, exact);
        CHECK(f.samples == g->activeVoxelCount());
        CHECK(f.maxAbsVoxels <= errorBoundVoxels(Encoding::Float, 3.0, vs));
        if (vs < 1e3) {
            const ErrorStats h = measureGridError(*g, Encoding::Half, exact);
            CHECK(h.maxAbsVoxels <= errorBoundVoxels(Encoding::Half, 3.0, vs));
            CHECK(h.maxAbsVoxels > f.maxAbsVoxels);
        }
        for (Encoding e : {Encoding::Float, Encoding::Fp16, Encoding::Fp8}) {
            const std::string encName = toString(e);
            CAPTURE(encName);
            NanoHandle nh = toNano(*g, e);
            CHECK((nanoEncoding(nh) == e));
            const ErrorStats n = measureNanoError(*g, nh, exact);
            CHECK(n.samples == g->activeVoxelCount());
            CHECK(n.maxAbsVoxels <= errorBoundVoxels(e, 3.0, vs));
            if (e == Encoding::Fp8) CHECK(n.maxAbsVoxels > 0.3 * errorBoundVoxels(e, 3.0, vs));
        }
    }
}

TEST_CASE("fp8 keeps the level-set class, background and inside/outside") {
    AnalyticSdf s(Sphere{Vec3d(0.0), 20.0});
    auto g = sampleNarrowBand(s, 1.0, 3.0);
    g->setName("ball");
    NanoHandle nh = toNano(*g, Encoding::Fp8);
    const auto* ng = nh.grid<nanovdb::Fp8>();
    REQUIRE(ng);
    CHECK((ng->gridClass() == nanovdb::GridClass::LevelSet));
    CHECK(std::string(ng->gridName()) == "ball");
    CHECK(ng->tree().background() == 3.0f);
    auto acc = ng->getAccessor();
    CHECK(acc.getValue(nanovdb::Coord(0, 0, 0)) == -3.0f);
    CHECK(acc.getValue(nanovdb::Coord(50, 0, 0)) == 3.0f);
    CHECK(acc.getValue(nanovdb::Coord(20, 0, 0)) == doctest::Approx(0.0).epsilon(0.02));
}
