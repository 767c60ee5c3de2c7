// Through the program: non-finite values in grid files are refused (never rendered
// into pixels).
#include "cli_util.h"

#include "core/levelset/nano.h"
#include "vdbio/nvdb_file.h"
#include "vdbio/vdb_file.h"

#include <doctest/doctest.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <fstream>
#include <limits>

using dmap::test::fileCount;
using dmap::test::readJson;
using dmap::test::runDmap;
using dmap::test::TempDir;
using dmap::test::writeText;

namespace {

const char* kBall = R"({
  "objects": [ { "name": "ball", "source": { "sphere": { "center": [0.3, 0.1, -0.2], "radius": 6 } }, "voxel_size": 0.5 } ],
  "camera": { "eye": [0, 0, 30], "look_at": [0, 0, 0], "fov": 30 },
  "image": { "width": 48, "height": 32 }
})";

/// The ball's grid with `value` written at an active voxel next to the surface (or
/// as the background), saved as .vdb and .nvdb.
void writeDamaged(const TempDir& tmp, float value, bool background) {
    dmap::initVdb();
    auto grids = dmap::readVdb(tmp / "ball.vdb");
    auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(grids[0]);
    REQUIRE(g);
    if (background) {
        auto copy = openvdb::FloatGrid::create(value);
        copy->setTransform(g->transform().copy());
        copy->setGridClass(openvdb::GRID_LEVEL_SET);
        copy->setName("ball");
        for (auto it = g->cbeginValueOn(); it; ++it) copy->tree().setValueOn(it.getCoord(), *it);
        g = copy;
    } else {
        g->tree().setValueOn(openvdb::Coord(0, 0, 12), value); // z = 6: the sphere's front
    }
    dmap::writeVdb(tmp / "bad.vdb", {g});
    std::vector<dmap::NanoHandle> h;
    h.push_back(dmap::toNano(*g, dmap::Encoding::Float));
    dmap::writeNvdb(tmp / "bad.nvdb", h);
}

} // namespace

TEST_CASE("stability: NaN or Inf in a grid file is refused by render and convert, nothing written") {
    TempDir tmp;
    writeText(tmp / "s.json", kBall);
    REQUIRE(runDmap("convert " + tmp / "s.json" + " -o " + tmp / "ball.vdb --quiet").status == 0);
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    for (const auto& [value, background] : {std::pair{nan, false}, {inf, false}, {-inf, false}, {nan, true}}) {
        CAPTURE(value);
        CAPTURE(background);
        writeDamaged(tmp, value, background);
        const size_t before = fileCount(tmp.path);
        for (const std::string& cmd : {"render " + tmp / "bad.vdb" + " -o " + tmp / "x.exr",          // dmap's direct reader
                                       "render " + tmp / "bad.vdb" + " -o " + tmp / "x.exr --encoding fp8", // OpenVDB's reader
                                       "render " + tmp / "bad.nvdb" + " -o " + tmp / "x.exr",
                                       "convert " + tmp / "bad.vdb" + " -o " + tmp / "x.nvdb"}) {
            CAPTURE(cmd);
            const auto r = runDmap(cmd);
            CHECK(r.status == 1);
            CHECK(r.output.find("non-finite") != std::string::npos);
            CHECK(r.output.find("bad.") != std::string::npos); // names the file
            CHECK(fileCount(tmp.path) == before);
        }
    }
}
