// dmap convert / info end to end: reports, encodings, warnings, and bad input that
// exits 1, names the problem and writes nothing.
#include "cli_util.h"

#include "core/grid/encoding.h"
#include "vdbio/vdb_file.h"

#include <doctest/doctest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <map>

using namespace dmap::test;

namespace {
const char* kSphere = R"({"objects": [{"name": "ball", "source": {"sphere": {"center": [1, 2, 3], "radius": 12}}}]})";
}

TEST_CASE("convert writes a level set and a report whose error is within the encoding bound") {
    TempDir t;
    writeText(t / "s.json", kSphere);
    for (const std::string enc : {"float", "half"}) {
        CAPTURE(enc);
        const auto r = runDmap("convert " + (t / "s.json") + " -o " + (t / "s.vdb") + " --encoding " + enc +
                               " --report " + (t / "r.json"));
        REQUIRE(r.status == 0);
        const auto rep = readJson(t / "r.json");
        REQUIRE(rep["grids"].size() == 1);
        const auto& g = rep["grids"][0];
        CHECK(g["name"] == "ball");
        CHECK(g["encoding"] == enc);
        CHECK(g["active_voxels"].get<long>() > 1000);
        CHECK(g["memory_bytes"].get<long>() > 0);
        CHECK(g["seconds"].get<double>() >= 0);
        CHECK(g["error"]["samples"] == g["active_voxels"]);
        CHECK(g["error"]["max_abs_voxels"].get<double>() <= g["error"]["bound_voxels"].get<double>());
        CHECK(rep["seconds"].get<double>() > 0);
    }
    for (const std::string enc : {"float", "fp16", "fp8"}) {
        CAPTURE(enc);
        const auto r = runDmap("convert " + (t / "s.json") + " -o " + (t / "s.nvdb") + " --encoding " + enc +
                               " --report " + (t / "r.json"));
        REQUIRE(r.status == 0);
        const auto g = readJson(t / "r.json")["grids"][0];
        CHECK(g["error"]["max_abs_voxels"].get<double>() <= g["error"]["bound_voxels"].get<double>());
        const auto info = runDmap("info " + (t / "s.nvdb") + " --json");
        REQUIRE(info.status == 0);
        const auto j = nlohmann::json::parse(info.output);
        CHECK(j["grids"][0]["encoding"] == enc);
        CHECK(j["grids"][0]["class"] == "level set");
        CHECK(j["grids"][0]["background"].get<double>() == 3.0);
    }
}

TEST_CASE("8-bit maps are small: fp8 .nvdb compressed by default, <= 1.5 bytes per active voxel, read back") {
    // A sphere of radius 60 voxels, half-width 3: a band as thin as the benchmark's.
    TempDir t;
    writeText(t / "s.json", R"({"objects": [{"name": "ball", "source": {"sphere": {"center": [0.3, 0.2, 0.1], "radius": 60}}}]})");
    std::map<std::string, double> perVoxel;
    std::map<std::string, int> hitsOf;
    for (const std::string codec : {"", "none", "zip", "blosc"}) {
        for (const std::string enc : {"float", "fp16", "fp8"}) {
            CAPTURE(codec);
            CAPTURE(enc);
            const std::string out = t / (enc + codec + ".nvdb");
            const auto r = runDmap("convert " + (t / "s.json") + " -o " + out + " --encoding " + enc +
                                   (codec.empty() ? "" : " --codec " + codec) + " --report " + (t / "r.json"));
            REQUIRE_MESSAGE(r.status == 0, r.output);
            const auto rep = readJson(t / "r.json");
            const std::string used = codec.empty() ? (enc == "float" ? "none" : "blosc") : codec;
            CHECK(rep["codec"] == used);
            CHECK(rep["file_bytes"].get<uint64_t>() == std::filesystem::file_size(out));
            const double bpv = rep["file_bytes_per_active_voxel"].get<double>();
            CHECK(bpv == doctest::Approx(double(std::filesystem::file_size(out)) / rep["grids"][0]["active_voxels"].get<double>()));
            perVoxel[enc + "/" + used] = bpv;
            // The error bound is the encoding's, whatever the codec (it is lossless).
            const auto& g = rep["grids"][0];
            CHECK(g["error"]["max_abs_voxels"].get<double>() <= g["error"]["bound_voxels"].get<double>());
            // Read back by dmap: the same render for every codec.
            const auto ren = runDmap("render " + out + " -o " + (t / (enc + codec + ".exr")) + " --res 48x32 --report " + (t / "rr.json"));
            REQUIRE_MESSAGE(ren.status == 0, ren.output);
            const int hits = readJson(t / "rr.json")["objects"][0]["hits"].get<int>();
            CHECK(hits > 150);
            if (!hitsOf.count(enc)) hitsOf[enc] = hits;
            CHECK(hits == hitsOf[enc]); // the same grid whatever the codec
        }
    }
    CHECK(perVoxel["fp8/blosc"] <= 1.5);
    CHECK(perVoxel["fp8/zip"] <= 1.5);
    CHECK(perVoxel["fp8/none"] > 3.0); // what the codec saves: leaves are 8^3, the band a third of them
    CHECK(perVoxel["fp16/blosc"] < perVoxel["fp16/none"] / 2);
    // A codec names a NanoVDB file codec: refused for .vdb, and unknown values refused.
    const auto v = runDmap("convert " + (t / "s.json") + " -o " + (t / "x.vdb") + " --codec zip");
    CHECK(v.status == 1);
    CHECK(v.output.find("write a .nvdb file") != std::string::npos);
    const auto u = runDmap("convert " + (t / "s.json") + " -o " + (t / "x.nvdb") + " --codec lz4");
    CHECK(u.status == 1);
    CHECK(u.output.find("valid: none, zip, blosc") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(t / "x.vdb"));
    CHECK_FALSE(std::filesystem::exists(t / "x.nvdb"));
}

TEST_CASE("info describes our files and files written by other tools") {
    TempDir t;
    writeText(t / "s.json", kSphere);
    REQUIRE(runDmap("convert " + (t / "s.json") + " -o " + (t / "s.vdb") + " --half-width 2").status == 0);
    const auto r = runDmap("info " + (t / "s.vdb") + " --json");
    REQUIRE(r.status == 0);
    const auto j = nlohmann::json::parse(r.output);
    const auto& g = j["grids"][0];
    CHECK(g["name"] == "ball");
    CHECK(g["class"] == "level set");
    CHECK(g["background"].get<double>() == 2.0);
    CHECK(g["metadata"]["dmap:half_width"].get<double>() == 2.0);
    CHECK(g["metadata"]["dmap:source"].get<std::string>().find("sphere radius 12") == 0);
    CHECK(g["metadata"].contains("dmap:max_error"));
    CHECK(g["index_bbox"][0][0].get<double>() == -12.0);
    CHECK(runDmap("info " + (t / "s.vdb")).output.find("active voxels") != std::string::npos);
    // One bounding-box rule for both formats: the world box of the active voxels' centres.
    REQUIRE(runDmap("convert " + (t / "s.vdb") + " -o " + (t / "s.nvdb") + " --quiet").status == 0);
    const auto n = nlohmann::json::parse(runDmap("info " + (t / "s.nvdb") + " --json").output)["grids"][0];
    CHECK(n["world_bbox"] == g["world_bbox"]);
    CHECK(n["index_bbox"] == g["index_bbox"]);

    if (std::system(("vdb_tool -sphere dim=64 radius=1 width=3 -write " + (t / "peer.vdb") + " >/dev/null 2>&1").c_str()) == 0) {
        const auto p = runDmap("info " + (t / "peer.vdb") + " --json");
        REQUIRE(p.status == 0);
        const auto pj = nlohmann::json::parse(p.output);
        CHECK(pj["grids"][0]["class"] == "level set");
        CHECK(pj["grids"][0]["active_voxels"].get<long>() > 1000);
    } else {
        MESSAGE("vdb_tool not installed: peer-file check skipped");
    }
}

TEST_CASE("a shape too small for the voxels gives an empty grid and a clear warning") {
    TempDir t;
    writeText(t / "s.json", R"({"objects": [{"source": {"sphere": {"center": [0.5, 0.5, 0.5], "radius": 0.2}}}]})");
    const auto r = runDmap("convert " + (t / "s.json") + " -o " + (t / "s.vdb") + " --report " + (t / "r.json"));
    CHECK(r.status == 0);
    CHECK(r.output.find("warning") != std::string::npos);
    CHECK(r.output.find("no voxel centre") != std::string::npos);
    const auto rep = readJson(t / "r.json");
    CHECK(rep["grids"][0]["active_voxels"] == 0);
    CHECK(rep["warnings"].size() == 1);
}

TEST_CASE("bad input: exit 1, a message naming key, place and range, nothing written or overwritten") {
    TempDir t;
    const std::string out = t / "keep.vdb";
    writeText(out, "earlier output");
    struct Case { const char* scene; const char* expect; };
    const Case cases[] = {
        {R"({"objects": [{"source": {"sphere": {"radius": -1}}}]})", "/objects/0/source/sphere/radius"},
        {R"({"objects": [{"source": {"sphere": {"radius": 1e400}}}]})", "radius"},
        {R"({"objects": [{"source": {"sphere": {"radius": 1}}, "voxel_size": 0}]})", "/objects/0/voxel_size"},
        {R"({"objects": [{"source": {"sphere": {"radius": 1, "centre": [0, 0, 0]}}}]})", "unknown key \"centre\""},
        {R"({"objects": [{"source": {"sphere": {"radius": 1}}, "voxelsize": 1}]})", "voxel_size"},
        {R"({"objects": [{"source": {"sphere": {"radius": NaN}}}]})", "not valid JSON"},
        {R"({"objects": []})", "no objects"},
        {R"({"objects": [{"source": {"sphere": {"radius": 1}}, "encoding": "fp8"}]})", ".nvdb"},
    };
    for (const auto& c : cases) {
        CAPTURE(c.scene);
        writeText(t / "bad.json", c.scene);
        const auto r = runDmap("convert " + (t / "bad.json") + " -o " + out + " --report " + (t / "r.json"));
        CHECK(r.status == 1);
        CHECK(r.output.find(c.expect) != std::string::npos);
        CHECK(r.output.find("bad.json") != std::string::npos);
        CHECK(readText(out) == "earlier output");
        CHECK(fileCount(t.path) == 2); // keep.vdb and bad.json only: no report, no temporaries
    }
    writeText(t / "ok.json", kSphere);
    const std::string flagCases[] = {"--voxel-size 0", "--voxel-size nan", "--half-width 0.1", "--encoding int4",
                                     "--encoding fp8", "--resolution 0"};
    for (const auto& f : flagCases) {
        CAPTURE(f);
        const auto r = runDmap("convert " + (t / "ok.json") + " -o " + out + " " + f);
        CHECK(r.status == 1);
        CHECK(readText(out) == "earlier output");
    }
    CHECK(runDmap("convert " + (t / "missing.json") + " -o " + out).status == 1);
    CHECK(runDmap("convert " + (t / "ok.json") + " -o " + (t / "x.png")).status == 1);
    CHECK(runDmap("convert " + (t / "ok.json") + " -o " + (t / "nofolder/x.vdb")).status == 1);
    CHECK(runDmap("info " + (t / "ok.json")).status == 1);
    writeText(t / "trunc.vdb", readText(out).substr(0, 5));
    CHECK(runDmap("info " + (t / "trunc.vdb")).status == 1);
    const auto mem = runDmap("convert " + (t / "ok.json") + " -o " + out + " --voxel-size 1e-5");
    CHECK(mem.status == 1);
    CHECK(mem.output.find("memory") != std::string::npos);
    CHECK(readText(out) == "earlier output");
}

TEST_CASE("a truncated .vdb is refused, not crashed on") {
    TempDir t;
    writeText(t / "s.json", kSphere);
    REQUIRE(runDmap("convert " + (t / "s.json") + " -o " + (t / "s.vdb")).status == 0);
    const std::string full = readText(t / "s.vdb");
    writeText(t / "cut.vdb", full.substr(0, full.size() / 2));
    const auto r = runDmap("info " + (t / "cut.vdb"));
    CHECK(r.status == 1);
    CHECK(r.output.find("cut.vdb") != std::string::npos);
}

TEST_CASE("command-line overrides and re-encoding an existing grid") {
    TempDir t;
    writeText(t / "s.json", kSphere);
    REQUIRE(runDmap("convert " + (t / "s.json") + " -o " + (t / "r.vdb") + " --resolution 64 --half-width 2.5 --report " +
                    (t / "r.json")).status == 0);
    const auto g = readJson(t / "r.json")["grids"][0];
    CHECK(g["voxel_size"].get<double>() == doctest::Approx(24.0 / 64.0)); // diameter 24 over 64 voxels
    CHECK(g["half_width"].get<double>() == 2.5);
    // A .vdb input is re-encoded: its grid, as fp8 in a .nvdb, measured against the sphere
    // its dmap:reference names; without that metadata there is no reference: error null.
    const auto r = runDmap("convert " + (t / "r.vdb") + " -o " + (t / "r.nvdb") + " --encoding fp8 --report " + (t / "n.json"));
    REQUIRE(r.status == 0);
    const auto n = readJson(t / "n.json")["grids"][0];
    CHECK(n["encoding"] == "fp8");
    CHECK(n["active_voxels"] == g["active_voxels"]);
    REQUIRE(n["error"].is_object());
    CHECK(n["error"]["max_abs_voxels"].get<double>() <= dmap::errorBoundVoxels(dmap::Encoding::Fp8, 2.5, 24.0 / 64.0));
    CHECK(n["error"]["max_abs_voxels"].get<double>() > 1e-4);                // really the fp8 values
    dmap::initVdb();
    auto grid = dmap::readVdb(t / "r.vdb")[0];
    grid->removeMeta("dmap:reference");
    dmap::writeVdb(t / "plain.vdb", {grid});
    REQUIRE(runDmap("convert " + (t / "plain.vdb") + " -o " + (t / "p.nvdb") + " --encoding fp8 --report " + (t / "p.json")).status == 0);
    CHECK(readJson(t / "p.json")["grids"][0]["error"].is_null());
    CHECK(runDmap("convert " + (t / "r.vdb") + " -o " + (t / "r.vdb")).status == 1); // would overwrite its input
    // Extensions in any case: .VDB and .NVDB are .vdb and .nvdb, as .EXR is .exr.
    REQUIRE(runDmap("convert " + (t / "s.json") + " -o " + (t / "UP.VDB") + " --quiet").status == 0);
    REQUIRE(runDmap("convert " + (t / "UP.VDB") + " -o " + (t / "UP.NVDB") + " --quiet").status == 0);
    CHECK(readJson(t / "r.json")["grids"][0]["active_voxels"].get<long long>() > 0);
    REQUIRE(runDmap("render " + (t / "UP.NVDB") + " -o " + (t / "UP.EXR") + " --res 8x8 --quiet").status == 0);
}

TEST_CASE("a raw mask with two labels gives one grid per label, each with its own mask block") {
    TempDir t;
    const int n = 16;
    std::string vox(n * n * n, '\0');
    for (int z = 0; z < n; ++z)
        for (int y = 0; y < n; ++y)
            for (int x = 0; x < n; ++x) {
                const int i = x + n * (y + n * z);
                if (x >= 3 && x < 7 && y >= 4 && y < 11 && z >= 4 && z < 11) vox[i] = 1;
                if (x >= 9 && x < 13 && y >= 4 && y < 11 && z >= 4 && z < 11) vox[i] = 2;
            }
    writeText(t / "m.raw", vox);
    const auto r = runDmap("convert " + (t / "m.raw") + " --dims 16,16,16 --spacing 1,1,1 --type u8 --labels all -o " +
                           (t / "m.vdb") + " --report " + (t / "r.json"));
    REQUIRE(r.status == 0);
    const auto rep = readJson(t / "r.json");
    REQUIRE(rep["grids"].size() == 2);
    CHECK(rep["grids"][0]["name"] == "label_1");
    CHECK(rep["grids"][1]["name"] == "label_2");
    CHECK(rep["grids"][0]["mask"]["foreground_voxels"] == 4 * 7 * 7);
    CHECK(rep["grids"][1]["mask"]["foreground_voxels"] == 4 * 7 * 7);
    CHECK(rep["mask"]["dims"][0] == 16);
    CHECK(rep["mask"]["method"] == "cesn"); // the default

    // --method overrides a scene's mask sources, as it sets a mask file's.
    writeText(t / "m.nhdr", "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 16 16 16\nspacings: 1 1 1\nencoding: raw\ndata file: m.raw\n");
    writeText(t / "m.json", R"({"objects": [{"name": "m", "source": {"mask": {"path": "m.nhdr", "label": 1, "method": "naive"}}}]})");
    for (const char* method : {"", "edt", "gaussian"}) {
        CAPTURE(method);
        const auto s = runDmap("convert " + (t / "m.json") + " -o " + (t / "s.vdb") + (*method ? std::string(" --method ") + method : "") +
                               " --quiet --report " + (t / "s.json"));
        REQUIRE_MESSAGE(s.status == 0, s.output);
        CHECK(readJson(t / "s.json")["mask"]["method"] == (*method ? method : "naive"));
    }
    writeText(t / "ball.json", R"({"objects": [{"source": {"sphere": {"radius": 1}}}]})");
    const auto none = runDmap("convert " + (t / "ball.json") + " -o " + (t / "b.vdb") + " --method edt");
    CHECK(none.status == 1);
    CHECK(none.output.find("--method applies to mask sources") != std::string::npos);
}

TEST_CASE("a grid file converts every level set with its name and metadata; --grid, --iso, resampling") {
    TempDir t;
    writeText(t / "s.json", kSphere);
    REQUIRE(runDmap("convert " + (t / "s.json") + " -o " + (t / "a.vdb") + " --voxel-size 0.5 --quiet").status == 0);
    dmap::initVdb();
    auto ls = openvdb::gridPtrCast<openvdb::FloatGrid>(dmap::readVdb(t / "a.vdb")[0]);
    ls->setName("ball");
    ls->insertMeta("author", openvdb::StringMetadata("someone"));
    auto second = ls->deepCopy();
    second->setName("second");
    auto vel = openvdb::Vec3SGrid::create();
    vel->setName("vel");
    vel->tree().setValueOn(openvdb::Coord(0), openvdb::Vec3s(1, 0, 0));
    auto fog = openvdb::FloatGrid::create(0.0f);
    fog->setName("density");
    fog->setGridClass(openvdb::GRID_FOG_VOLUME);
    for (int i = -12; i <= 12; ++i)
        for (int j = -12; j <= 12; ++j)
            for (int k = -12; k <= 12; ++k)
                fog->tree().setValueOn(openvdb::Coord(i, j, k), std::clamp(float(8.0 - std::sqrt(double(i * i + j * j + k * k))), 0.0f, 1.0f));
    dmap::writeVdb(t / "multi.vdb", {ls, second, vel, fog});

    // Every float level set, named as in the input, its metadata kept; the rest warned about.
    auto r = runDmap("convert " + (t / "multi.vdb") + " -o " + (t / "out.vdb") + " --report " + (t / "r.json"));
    REQUIRE_MESSAGE(r.status == 0, r.output);
    auto rep = readJson(t / "r.json");
    REQUIRE(rep["grids"].size() == 2);
    CHECK(rep["grids"][0]["name"] == "ball");
    CHECK(rep["grids"][1]["name"] == "second");
    CHECK(rep["warnings"].size() == 2);
    CHECK(rep["warnings"].dump().find("\\\"vel\\\" (vec3s") != std::string::npos);
    CHECK(rep["warnings"].dump().find("fog volume") != std::string::npos);
    const auto out = dmap::readVdb(t / "out.vdb");
    REQUIRE(out.size() == 2);
    CHECK(out[0]->metaValue<std::string>("author") == "someone");
    CHECK(out[0]->activeVoxelCount() == ls->activeVoxelCount());

    // A fog volume named alone is refused with its class, unless --iso says where its surface is.
    r = runDmap("convert " + (t / "multi.vdb") + " -o " + (t / "f.vdb") + " --grid density");
    CHECK(r.status == 1);
    CHECK(r.output.find("fog volume") != std::string::npos);
    CHECK(r.output.find("--iso") != std::string::npos);
    CHECK(!std::filesystem::exists(t / "f.vdb"));
    r = runDmap("convert " + (t / "multi.vdb") + " -o " + (t / "f.vdb") + " --grid density --iso 0.5 --quiet --report " + (t / "f.json"));
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(dmap::readVdb(t / "f.vdb")[0]);
    CHECK(f->getGridClass() == openvdb::GRID_LEVEL_SET);
    CHECK(f->getName() == "density");
    // The 0.5 crossing of the fog lies 7.5 voxels from the centre: the level set's zero there.
    CHECK(std::abs(f->tree().getValue(openvdb::Coord(7, 0, 0)) + 0.5f) < 0.2f);
    CHECK(std::abs(f->tree().getValue(openvdb::Coord(8, 0, 0)) - 0.5f) < 0.2f);
    CHECK(runDmap("convert " + (t / "multi.vdb") + " -o " + (t / "g.vdb") + " --grid nothere").output.find("no grid named") != std::string::npos);

    // Narrower at the same voxels: exact; another voxel size: rebuilt, its error reported.
    r = runDmap("convert " + (t / "multi.vdb") + " -o " + (t / "n.vdb") + " --grid ball --half-width 2 --quiet --report " + (t / "n.json"));
    REQUIRE_MESSAGE(r.status == 0, r.output);
    rep = readJson(t / "n.json");
    CHECK(rep["grids"][0]["resample"]["error_against_input"]["max_abs_voxels"] == 0.0);
    CHECK(rep["grids"][0]["half_width"] == 2.0);
    const auto n = openvdb::gridPtrCast<openvdb::FloatGrid>(dmap::readVdb(t / "n.vdb")[0]);
    for (auto it = n->cbeginValueOn(); it; ++it) {
        REQUIRE(std::abs(*it) < 1.0f); // 2 voxels of 0.5
        REQUIRE(*it == ls->tree().getValue(it.getCoord()));
    }
    r = runDmap("convert " + (t / "multi.vdb") + " -o " + (t / "v.vdb") + " --grid ball --voxel-size 0.25 --quiet --report " + (t / "v.json"));
    REQUIRE_MESSAGE(r.status == 0, r.output);
    rep = readJson(t / "v.json");
    CHECK(rep["grids"][0]["voxel_size"] == 0.25);
    CHECK(rep["grids"][0]["resample"]["error_against_input"]["mean_abs_voxels"].get<double>() < 0.1);
    CHECK(rep["grids"][0]["error"]["mean_abs_voxels"].get<double>() < 0.1); // against the sphere its metadata names

    // .nvdb in, .vdb out.
    REQUIRE(runDmap("convert " + (t / "out.vdb") + " -o " + (t / "out.nvdb") + " --quiet").status == 0);
    r = runDmap("convert " + (t / "out.nvdb") + " -o " + (t / "back.vdb") + " --quiet");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto back = dmap::readVdb(t / "back.vdb");
    REQUIRE(back.size() == 2);
    CHECK(back[1]->getName() == "second");
    CHECK(back[0]->activeVoxelCount() == ls->activeVoxelCount());
}
