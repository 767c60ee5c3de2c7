// The analytic band written straight into NanoVDB (core/levelset/nano_band.h):
// byte for byte the grid that sampling into OpenVDB and converting gives.
#include "core/base/errors.h"
#include "core/levelset/error_metrics.h"
#include "core/levelset/nano.h"
#include "core/levelset/nano_band.h"
#include "core/levelset/narrowband.h"

#include <doctest/doctest.h>

#include <nanovdb/NanoVDB.h>

#include <cstring>
#include <vector>

using namespace dmap;

namespace {

struct Case {
    const char* what;
    ShapeParams shape;
    double vs, hw;
};

} // namespace

TEST_CASE("nano band: every encoding byte for byte the converted float band, with the same statistics and errors") {
    const std::vector<Case> cases = {
        {"sphere r 10 at 0.5", Sphere{Vec3d(0.31, 0.17, -0.23), 10.0}, 0.5, 3.0},
        {"sphere r 1.2 at 1, half-width 1", Sphere{Vec3d(0.1, 0.2, 0.3), 1.2}, 1.0, 1.0},
        {"torus", Torus{Vec3d(0.2, 0.1, 0.3), 12.0, 4.0, Vec3d(0.3, 1.0, 0.2)}, 0.7, 3.0},
        {"box off-axis", Box{Vec3d(0.2, 0.1, 0.3), Vec3d(16.0), Vec3d(20.0, 30.0, 10.0)}, 0.45, 2.5},
        {"tetrahedron", Tetrahedron{Vec3d(1.0, -2.0, 0.5), 9.0, Vec3d(45.0, 45.0, 0.0)}, 0.3, 3.0},
        {"sphere r 300 (several 128^3 nodes and interior tiles)", Sphere{Vec3d(0.0), 300.0}, 1.0, 3.0},
        {"sphere across a 4096 boundary", Sphere{Vec3d(4096.3, -4095.6, 0.2), 40.0}, 1.0, 3.0},
        {"sphere far from the origin", Sphere{Vec3d(1.0e5, -2.0e5, 3.0e4), 5.0}, 0.5, 3.0},
        {"sphere smaller than a voxel (empty)", Sphere{Vec3d(0.5, 0.5, 0.5), 0.2}, 1.0, 3.0},
    };
    for (const Case& c : cases)
        for (const Encoding e : {Encoding::Float, Encoding::Fp16, Encoding::Fp8}) {
            CAPTURE(c.what);
            CAPTURE(toString(e));
            const AnalyticSdf sdf(c.shape);
            BandStats sf, sn;
            openvdb::FloatGrid::Ptr grid = sampleNarrowBand(sdf, c.vs, c.hw, true, &sf);
            grid->setName("shape");
            const NanoHandle want = toNano(*grid, e, NanoUse::File);
            ErrorStats stored;
            const NanoHandle got = sampleNarrowBandNano(sdf, c.vs, c.hw, e, "shape", true, &sn, &stored);
            REQUIRE(got.size() == want.size());
            CHECK(std::memcmp(got.data(), want.data(), want.size()) == 0);
            CHECK(got.gridMetaData()->checksum() == want.gridMetaData()->checksum());
            CHECK(sn.leafNodes == sf.leafNodes);
            CHECK(sn.activeVoxels == sf.activeVoxels);
            CHECK(sn.insideVoxels == sf.insideVoxels);
            CHECK(sn.tiles == sf.tiles);
            if (sf.activeVoxels > 0) {
                const ErrorStats ref = measureNanoError(*grid, want, [&](const Vec3d& p) { return sdf.distance(p); });
                CHECK(stored.samples == ref.samples);
                CHECK(stored.maxAbsVoxels == ref.maxAbsVoxels);
                CHECK(stored.meanAbsVoxels == ref.meanAbsVoxels);
            }
            // Serial and threaded give the same bytes.
            const NanoHandle serial = sampleNarrowBandNano(sdf, c.vs, c.hw, e, "shape", false);
            REQUIRE(serial.size() == got.size());
            CHECK(std::memcmp(serial.data(), got.data(), got.size()) == 0);
        }
}

TEST_CASE("nano band: refused before allocating when the estimate exceeds the memory budget") {
    const AnalyticSdf big(Sphere{Vec3d(0.0), 1.0e6});
    CHECK_THROWS_AS(sampleNarrowBandNano(big, 1.0, 3.0, Encoding::Fp8, "big"), ResourceError);
    CHECK_THROWS_AS(sampleNarrowBandNano(AnalyticSdf(Sphere{Vec3d(0.0), 1.0}), 0.1, 3.0, Encoding::Half, "h"), UserError);
}
