// The two programs (cli/commands.h): the front end (DMAP_EXE, build/dmap) does not
// link libopenvdb, renders .vdb files the direct reader takes and .nvdb files
// itself, and hands everything else to dmap-openvdb (DMAP_FULL_EXE) beside it.
#include "cli_util.h"
#include "core/nano.h"
#include "core/narrowband.h"
#include "core/shapes.h"
#include "vdbio/vdb_file.h"

#include <doctest/doctest.h>
#include <openvdb/io/Stream.h>

#include <filesystem>
#include <fstream>
#include <regex>

using namespace dmap;
using dmap::test::runDmap;
using dmap::test::runProgram;
namespace fs = std::filesystem;

namespace {

/// The NEEDED entries of an ELF file's dynamic section, as readelf lists them.
std::vector<std::string> neededLibraries(const std::string& program) {
    const auto r = runProgram("readelf", "-d " + program);
    REQUIRE(r.status == 0);
    std::vector<std::string> out;
    const std::regex needed(R"(\(NEEDED\)\s+Shared library: \[([^\]]+)\])");
    for (auto it = std::sregex_iterator(r.output.begin(), r.output.end(), needed); it != std::sregex_iterator(); ++it)
        out.push_back((*it)[1]);
    return out;
}

bool mentions(const std::vector<std::string>& libs, const std::string& part) {
    for (const auto& l : libs)
        if (l.find(part) != std::string::npos) return true;
    return false;
}

openvdb::FloatGrid::Ptr ball() {
    auto g = sampleNarrowBand(AnalyticSdf(Sphere{Vec3d(0.0), 12.0}), 1.0, 3.0);
    g->setName("ball");
    return g;
}

const std::string kView = " --eye 0,0,50 --look-at 0,0,0 --res 48x32 --quiet";

} // namespace

TEST_CASE("front end: dmap does not link libopenvdb, dmap-openvdb does") {
    const auto front = neededLibraries(DMAP_EXE);
    const auto full = neededLibraries(DMAP_FULL_EXE);
    CAPTURE(front.size());
    REQUIRE_FALSE(front.empty()); // the check sees the section (libc at least)
    CHECK_FALSE(mentions(front, "libopenvdb"));
    CHECK(mentions(full, "libopenvdb"));
}

TEST_CASE("front end: renders .vdb and .nvdb itself, hands the rest to dmap-openvdb, which must be beside it") {
    initVdb();
    dmap::test::TempDir d;
    writeVdb(d / "s.vdb", {ball()});
    std::vector<NanoHandle> nano;
    nano.push_back(toNano(*ball(), Encoding::Fp16));
    writeNvdb(d / "s.nvdb", nano);
    {
        // io::Stream with a vector grid first: the direct reader declines it.
        auto v = openvdb::Vec3fGrid::create();
        v->setName("velocity");
        std::ofstream os(d / "declined.vdb", std::ios::binary);
        openvdb::io::Stream(os).write(openvdb::GridPtrVec{v, ball()});
    }
    // The front end alone in a folder: no dmap-openvdb to hand over to.
    const fs::path alone = d.path / "alone";
    fs::create_directories(alone);
    fs::copy_file(DMAP_EXE, alone / "dmap");
    const std::string lone = (alone / "dmap").string();

    // Rendered by the front end itself, identical to the full program's image.
    const auto own = runProgram(lone, "render " + (d / "s.vdb") + " -o " + (d / "a.exr") + " --png " + (d / "a.png") + kView);
    CHECK(own.status == 0);
    CHECK(own.output.empty());
    const auto full = runProgram(DMAP_FULL_EXE, "render " + (d / "s.vdb") + " -o " + (d / "b.exr") + " --png " + (d / "b.png") + kView);
    REQUIRE(full.status == 0);
    CHECK(dmap::test::readText(d / "a.png") == dmap::test::readText(d / "b.png"));
    CHECK(runProgram(lone, "render " + (d / "s.nvdb") + " -o " + (d / "n.exr") + kView).status == 0);
    CHECK(runProgram(lone, "--version").output == "dmap 0.1.0\n");

    // Handed over: exit 1 naming the missing program, nothing written.
    const std::string expected = (alone / "dmap-openvdb").string();
    const auto before = dmap::test::fileCount(d.path);
    for (const std::string& args :
         {"convert " + std::string(DMAP_SCENES_DIR) + "/fig3_sphere.json -o " + (d / "c.vdb") + " --report " + (d / "c.json"),
          "info " + (d / "s.vdb"),
          "render " + std::string(DMAP_SCENES_DIR) + "/fig3_sphere.json -o " + (d / "c.exr") + kView,
          "render " + (d / "declined.vdb") + " -o " + (d / "c.exr") + kView,
          "render " + (d / "s.vdb") + " -o " + (d / "c.exr") + " --encoding fp8" + kView}) {
        CAPTURE(args);
        const auto r = runProgram(lone, args);
        CHECK(r.status == 1);
        CHECK(r.output.find("dmap: error: " + expected + ": cannot run the full dmap program") != std::string::npos);
    }
    CHECK(dmap::test::fileCount(d.path) == before);

    // Beside dmap-openvdb (the build folder), the same commands work end to end.
    const auto conv = runDmap("convert " + std::string(DMAP_SCENES_DIR) + "/fig3_sphere.json -o " + (d / "c.vdb") + " --quiet --report " + (d / "c.json"));
    CHECK(conv.status == 0);
    CHECK(dmap::test::readJson(d / "c.json")["command"] == "convert");
    const auto info = runDmap("info " + (d / "c.vdb"));
    CHECK(info.status == 0);
    CHECK(info.output.find("grid \"sphere\"") != std::string::npos);
    CHECK(runDmap("render " + std::string(DMAP_SCENES_DIR) + "/fig3_sphere.json -o " + (d / "c.exr") + kView).status == 0);
    const auto declined = runDmap("render " + (d / "declined.vdb") + " -o " + (d / "d.exr") + " --png " + (d / "d.png") + kView);
    CHECK(declined.status == 0);
    CHECK(dmap::test::readText(d / "d.png") == dmap::test::readText(d / "a.png"));
    CHECK(runDmap("render " + (d / "s.vdb") + " -o " + (d / "e.exr") + " --encoding fp8" + kView).status == 0);
    // Exit statuses and errors come from the full program.
    const auto bad = runDmap("convert " + (d / "missing.json") + " -o " + (d / "m.vdb"));
    CHECK(bad.status == 1);
    CHECK(bad.output.find("missing.json") != std::string::npos);
    CHECK_FALSE(fs::exists(d / "m.vdb"));
}
