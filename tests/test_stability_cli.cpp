// Through the program: non-finite values in grid files are refused (never rendered
// into pixels), errors are measured wherever a reference exists (masks voxelised
// from a shape, grid files naming their analytic source), and the render report
// lists what was built and what was skipped.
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

TEST_CASE("stability: a grid file's dmap:reference gives render errors; the report lists built and skipped work") {
    TempDir tmp;
    writeText(tmp / "s.json", kBall);
    REQUIRE(runDmap("convert " + tmp / "s.json" + " -o " + tmp / "ball.vdb --quiet").status == 0);
    dmap::initVdb();
    const auto g = dmap::readVdb(tmp / "ball.vdb")[0];
    CHECK(dmap::referenceMetadata(*g) == R"({"sphere":{"center":[0.3,0.1,-0.2],"radius":6.0}})");

    // A grid file with a reference: normal and hit errors measured, as for the scene.
    auto r = runDmap("render " + tmp / "ball.vdb" + " -o " + tmp / "a.exr --res 48x32 --eye 0,0,30 --look-at 0,0,0 --fov 30 --quiet --report " +
                     tmp / "a.json");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto a = readJson(tmp / "a.json");
    r = runDmap("render " + tmp / "s.json" + " -o " + tmp / "b.exr --quiet --report " + tmp / "b.json");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto b = readJson(tmp / "b.json");
    REQUIRE(a["objects"][0].contains("normal_error_deg"));
    CHECK(a["objects"][0]["normal_error_deg"]["mean"].get<double>() == doctest::Approx(b["objects"][0]["normal_error_deg"]["mean"].get<double>()));
    CHECK(a["objects"][0]["normal_error_deg"]["mean"].get<double>() < 0.5);
    CHECK(a["work"]["built"]["error_reference"] == nlohmann::json::array({"ball"}));

    // Nothing optional asked: no AOV, no normal field, no compositing loop, no whole-image RGBA.
    for (const char* k : {"aovs", "normal_fields", "compositing_loop", "general_pixel_loop", "rgba_image"}) {
        CAPTURE(k);
        CHECK(b["work"]["skipped"].contains(k));
        CHECK_FALSE(b["work"]["built"].contains(k));
    }
    CHECK(a["work"]["built"]["leaves_decoded"].get<long long>() > 0);

    // Asking for each builds exactly it.
    writeText(tmp / "t.json", R"({
      "objects": [ { "name": "ball", "source": { "sphere": { "center": [0, 0, 0], "radius": 6 } }, "voxel_size": 0.5,
                     "normals": { "gaussian": 7 }, "material": { "opacity": 0.5 } } ],
      "camera": { "eye": [0, 0, 30], "look_at": [0, 0, 0], "fov": 30 }, "image": { "width": 48, "height": 32 } })");
    r = runDmap("render " + tmp / "t.json" + " -o " + tmp / "t.exr --aov depth,error --float --quiet --report " + tmp / "t.json.r");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto t = readJson(tmp / "t.json.r");
    CHECK(t["work"]["built"]["aovs"] == nlohmann::json::array({"depth", "error"}));
    CHECK(t["work"]["built"]["normal_fields"]["ball"]["estimator"] == "gaussian7");
    CHECK(t["work"]["built"].contains("compositing_loop"));
    CHECK(t["work"]["built"].contains("general_pixel_loop"));
    CHECK(t["work"]["built"].contains("rgba_image"));
    CHECK(t["work"]["skipped"].empty());
}

TEST_CASE("stability: render warns when the band is too narrow for the distance normal") {
    TempDir tmp;
    writeText(tmp / "s.json", kBall);
    REQUIRE(runDmap("convert " + tmp / "s.json" + " -o " + tmp / "thin.vdb --half-width 1 --quiet").status == 0);
    const auto r = runDmap("render " + tmp / "thin.vdb" + " -o " + tmp / "x.exr --res 16x16 --report " + tmp / "r.json");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    CHECK(r.output.find("half-width of 1 voxels is below the 2") != std::string::npos);
    CHECK(readJson(tmp / "r.json")["warnings"].size() == 1);
}

TEST_CASE("stability: a mask naming its analytic origin is measured against the exact surface") {
    // A raw u8 mask of a sphere of radius 8 voxels (centre between voxels), 1 mm voxels.
    TempDir tmp;
    const int n = 24;
    const double c = 11.3, R = 8.0;
    std::string bytes(size_t(n) * n * n, '\0');
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                bytes[(size_t(k) * n + j) * n + i] = char((i - c) * (i - c) + (j - c) * (j - c) + (k - c) * (k - c) < R * R);
    writeText(tmp / "ball.raw", bytes);
    writeText(tmp / "m.json", R"({ "objects": [ { "name": "ball", "source": { "mask": { "path": "ball.nhdr",
        "reference": { "sphere": { "center": [11.3, 11.3, 11.3], "radius": 8 } } } } } ] })");
    writeText(tmp / "ball.nhdr", "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 24 24 24\nspacings: 1 1 1\nencoding: raw\ndata file: ball.raw\n");
    for (const char* enc : {"float", "fp8"}) {
        CAPTURE(enc);
        const std::string out = tmp / (std::string("m.") + (std::string(enc) == "fp8" ? "nvdb" : "vdb"));
        const auto r = runDmap("convert " + tmp / "m.json" + " -o " + out + " --encoding " + enc + " --quiet --report " + tmp / "r.json");
        REQUIRE_MESSAGE(r.status == 0, r.output);
        const auto rep = readJson(tmp / "r.json");
        const auto& m = rep["mask"];
        CHECK(m["reference"] == "sphere radius 8 at (11.3, 11.3, 11.3)");
        // A cesn net of an 8-voxel sphere lies within about a tenth of a voxel of it.
        CHECK(m["net_error"]["mean_abs_voxels"].get<double>() < 0.06);
        CHECK(m["net_error"]["max_abs_voxels"].get<double>() < 0.25);
        CHECK(m["crossing_error"]["mean_abs_voxels"].get<double>() < 0.06);
        CHECK(m["sign_agreement_boundary"].get<double>() == 1.0);
        CHECK(m["boundary_voxels"].get<long long>() > 1000);
        const auto& e = rep["grids"][0]["error"];
        REQUIRE(e.is_object());
        CHECK(e["mean_abs_voxels"].get<double>() < 0.1);
        CHECK(e["samples"].get<long long>() == rep["grids"][0]["active_voxels"].get<long long>());
    }
    // Rendered from the .vdb: normal errors against the reference sphere.
    const auto r = runDmap("render " + tmp / "m.vdb" + " -o " + tmp / "m.exr --res 64x64 --quiet --report " + tmp / "rr.json");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto rr = readJson(tmp / "rr.json");
    CHECK(rr["objects"][0]["normal_error_deg"]["mean"].get<double>() < 3.0);
    CHECK(rr["objects"][0]["hit_error_voxels"]["mean"].get<double>() < 0.1);
}
