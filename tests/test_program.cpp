// One program: build/dmap alone, copied into an empty folder, runs every
// command (convert, info, render of scenes, .vdb through either reader, .nvdb).
#include "cli_util.h"
#include "core/levelset/nano.h"
#include "core/levelset/narrowband.h"
#include "core/analytic/shapes.h"
#include "vdbio/vdb_file.h"

#include <doctest/doctest.h>
#include <openvdb/io/Stream.h>

#include <filesystem>
#include <fstream>

using namespace dmap;
using dmap::test::runProgram;
namespace fs = std::filesystem;

namespace {

openvdb::FloatGrid::Ptr ball() {
    auto g = sampleNarrowBand(AnalyticSdf(Sphere{Vec3d(0.0), 12.0}), 1.0, 3.0);
    g->setName("ball");
    return g;
}

const std::string kView = " --eye 0,0,50 --look-at 0,0,0 --res 48x32 --quiet";

} // namespace

TEST_CASE("one program: a copy of dmap alone in a folder runs every command") {
    initVdb();
    dmap::test::TempDir d;
    writeVdb(d / "s.vdb", {ball()});
    std::vector<NanoHandle> nano;
    nano.push_back(toNano(*ball(), Encoding::Fp16));
    writeNvdb(d / "s.nvdb", nano);
    {
        // io::Stream with a vector grid first: the direct reader declines it and
        // OpenVDB's reader takes over.
        auto v = openvdb::Vec3fGrid::create();
        v->setName("velocity");
        std::ofstream os(d / "declined.vdb", std::ios::binary);
        openvdb::io::Stream(os).write(openvdb::GridPtrVec{v, ball()});
    }
    const fs::path alone = d.path / "alone";
    fs::create_directories(alone);
    fs::copy_file(DMAP_EXE, alone / "dmap");
    const std::string lone = (alone / "dmap").string();
    CHECK(runProgram(lone, "--version").output == std::string("dmap ") + DMAP_VERSION + "\n");

    const auto direct = runProgram(lone, "render " + (d / "s.vdb") + " -o " + (d / "a.exr") + " --png " + (d / "a.png") + kView);
    CHECK_MESSAGE(direct.status == 0, direct.output);
    CHECK(direct.output.empty());
    const auto declined = runProgram(lone, "render " + (d / "declined.vdb") + " -o " + (d / "d.exr") + " --png " + (d / "d.png") + kView);
    CHECK_MESSAGE(declined.status == 0, declined.output);
    // The same grid through either reader: the same pixels.
    CHECK(dmap::test::readText(d / "d.png") == dmap::test::readText(d / "a.png"));
    CHECK(runProgram(lone, "render " + (d / "s.nvdb") + " -o " + (d / "n.exr") + kView).status == 0);
    CHECK(runProgram(lone, "render " + (d / "s.vdb") + " -o " + (d / "e.exr") + " --encoding fp8" + kView).status == 0);

    const auto conv = runProgram(lone, "convert " + std::string(DMAP_SCENES_DIR) + "/fig3_sphere.json -o " + (d / "c.vdb") +
                                           " --quiet --report " + (d / "c.json"));
    CHECK_MESSAGE(conv.status == 0, conv.output);
    CHECK(dmap::test::readJson(d / "c.json")["command"] == "convert");
    const auto info = runProgram(lone, "info " + (d / "c.vdb"));
    CHECK(info.status == 0);
    CHECK(info.output.find("grid \"sphere\"") != std::string::npos);
    CHECK(runProgram(lone, "render " + std::string(DMAP_SCENES_DIR) + "/fig3_sphere.json -o " + (d / "c.exr") + kView).status == 0);

    const auto bad = runProgram(lone, "convert " + (d / "missing.json") + " -o " + (d / "m.vdb"));
    CHECK(bad.status == 1);
    CHECK(bad.output.find("missing.json") != std::string::npos);
    CHECK_FALSE(fs::exists(d / "m.vdb"));
}
