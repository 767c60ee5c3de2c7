// dmap convert on mesh files through the real program (DMAP_EXE): reports and bad input.
#include <doctest/doctest.h>
#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace fs = std::filesystem;

namespace {

struct Run {
    int status = -1;
    std::string err;
};

Run runDmap(const std::string& args, const fs::path& dir) {
    const fs::path errFile = dir / "stderr.txt";
    const std::string cmd = std::string(DMAP_EXE) + " convert " + args + " 2> " + errFile.string();
    const int rc = std::system(cmd.c_str());
    Run r;
    r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    std::ifstream is(errFile);
    std::stringstream ss;
    ss << is.rdbuf();
    r.err = ss.str();
    return r;
}

void writeText(const fs::path& p, const std::string& s) {
    std::ofstream os(p, std::ios::binary);
    os << s;
}

fs::path scratch(const char* name) {
    const fs::path d = fs::temp_directory_path() / name;
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

} // namespace

TEST_CASE("dmap convert MESH: report with mesh and error blocks, stages, the written grid") {
    const fs::path dir = scratch("dmap_test_mesh_cli");
    const std::string cube = std::string(DMAP_SCENES_DIR) + "/fig4_polygon_cube.obj";
    const fs::path out = dir / "cube.vdb", rep = dir / "r.json";
    const Run r = runDmap(cube + " -o " + out.string() + " --voxel-size 1 --half-width 3 --report " + rep.string() + " --quiet", dir);
    REQUIRE(r.status == 0);
    CHECK(fs::exists(out));
    std::ifstream is(rep);
    const nlohmann::json j = nlohmann::json::parse(is);
    CHECK(j["mesh"]["triangles"] == 12);
    CHECK(j["mesh"]["vertices"] == 8);
    CHECK(j["mesh"]["boundary_edges"] == 0);
    CHECK(j["mesh"]["nonmanifold_edges"] == 0);
    CHECK(j["mesh"]["components"] == 1);
    CHECK(j["mesh"]["sign_method"] == "flood");
    const auto& g = j["grids"][0];
    CHECK(g["error"]["samples"].get<int>() >= 10000);
    CHECK(g["error"]["max_abs_voxels"].get<double>() < 1e-3);
    CHECK(g["error"]["sign_agreement"].get<double>() == doctest::Approx(1.0));
    for (const char* s : {"load", "distance", "sign"}) CHECK(g["stages"].contains(s));
    CHECK(j["stages"].contains("write"));

    // --sign winding is honoured and reported.
    const Run w = runDmap(cube + " -o " + out.string() + " --voxel-size 1 --sign winding --report " + rep.string() + " --quiet", dir);
    REQUIRE(w.status == 0);
    std::ifstream is2(rep);
    CHECK(nlohmann::json::parse(is2)["mesh"]["sign_method"] == "winding");

    // --mesh-engine openvdb (meshToVolume + repair) gives the same active voxels and
    // is reported; an unknown engine is refused with the valid ones.
    const Run d = runDmap(cube + " -o " + out.string() + " --voxel-size 1 --report " + rep.string() + " --quiet", dir);
    REQUIRE(d.status == 0);
    std::ifstream isd(rep);
    const nlohmann::json jd = nlohmann::json::parse(isd);
    CHECK(jd["mesh"]["engine"] == "dmap");
    const Run o = runDmap(cube + " -o " + out.string() + " --voxel-size 1 --mesh-engine openvdb --report " + rep.string() + " --quiet", dir);
    REQUIRE(o.status == 0);
    std::ifstream iso(rep);
    const nlohmann::json jo = nlohmann::json::parse(iso);
    CHECK(jo["mesh"]["engine"] == "openvdb");
    CHECK(jo["grids"][0]["active_voxels"] == jd["grids"][0]["active_voxels"]);
    CHECK(jo["grids"][0]["error"]["max_abs_voxels"].get<double>() < 1e-3);
    const Run bad = runDmap(cube + " -o " + (dir / "x.vdb").string() + " --mesh-engine fast", dir);
    CHECK(bad.status == 1);
    CHECK(bad.err.find("dmap, openvdb") != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "x.vdb"));
    fs::remove_all(dir);
}

namespace {

/// The distance of the first grid of a .vdb at world point p (trilinear).
double sampleVdb(const fs::path& file, const openvdb::Vec3d& p) {
    openvdb::initialize();
    openvdb::io::File f(file.string());
    f.open();
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(f.readGrid(f.beginName().gridName()));
    f.close();
    return openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler>(*grid).wsSample(p);
}

} // namespace

TEST_CASE("dmap convert MESH --up-axis z: the mesh as Blender imports it, (x, y, z) -> (x, -z, y)") {
    const fs::path dir = scratch("dmap_test_mesh_up_axis");
    // A box [1,3] x [2,5] x [-4,-1] as an OBJ (outward triangles); Z-up it is [1,3] x [1,4] x [2,5].
    writeText(dir / "box.obj", "v 1 2 -4\nv 3 2 -4\nv 3 5 -4\nv 1 5 -4\nv 1 2 -1\nv 3 2 -1\nv 3 5 -1\nv 1 5 -1\n"
                               "f 1 4 3\nf 1 3 2\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\n"
                               "f 4 8 7\nf 4 7 3\nf 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6\n");
    const std::string base = (dir / "box.obj").string() + " --voxel-size 0.125 --quiet";
    REQUIRE(runDmap(base + " -o " + (dir / "y.vdb").string(), dir).status == 0);
    REQUIRE(runDmap(base + " --up-axis z -o " + (dir / "z.vdb").string() + " --report " + (dir / "r.json").string(), dir).status == 0);
    using V = openvdb::Vec3d;
    // Points 0.2 outside three faces, and the centre of a face, in the file's frame.
    const V pts[] = {V(2, 3.5, -0.8), V(3.2, 3, -2), V(2, 1.8, -2.5), V(1, 3.5, -2.5)};
    const double want[] = {0.2, 0.2, 0.2, 0.0};
    for (int i = 0; i < 4; ++i) {
        CAPTURE(i);
        const V p = pts[i], q(p[0], -p[2], p[1]);
        CHECK(sampleVdb(dir / "y.vdb", p) == doctest::Approx(want[i]).epsilon(1e-5));
        CHECK(sampleVdb(dir / "z.vdb", q) == doctest::Approx(want[i]).epsilon(1e-5));
    }
    // The unrotated point is far from the rotated box: outside the band, at +background.
    CHECK(sampleVdb(dir / "z.vdb", pts[0]) == doctest::Approx(3 * 0.125));
    std::ifstream is(dir / "r.json");
    const nlohmann::json j = nlohmann::json::parse(is);
    CHECK(j["mesh"]["up_axis"] == "z");
    CHECK(j["grids"][0]["error"]["max_abs_voxels"].get<double>() < 1e-3);

    // Bad values and inputs it does not apply to are refused, nothing written.
    const Run bad = runDmap(base + " --up-axis x -o " + (dir / "x.vdb").string(), dir);
    CHECK(bad.status == 1);
    CHECK(bad.err.find("valid: y") != std::string::npos);
    const Run notMesh = runDmap((dir / "y.vdb").string() + " --up-axis z -o " + (dir / "x.vdb").string(), dir);
    CHECK(notMesh.status == 1);
    CHECK(notMesh.err.find("applies to meshes") != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "x.vdb"));

    // The scene key does the same as the flag.
    writeText(dir / "s.json", R"({"objects": [{"name": "box", "voxel_size": 0.125,
      "source": {"mesh": {"path": "box.obj", "up_axis": "z"}}}]})");
    REQUIRE(runDmap((dir / "s.json").string() + " -o " + (dir / "s.vdb").string() + " --quiet", dir).status == 0);
    CHECK(sampleVdb(dir / "s.vdb", V(2, 0.8, 3.5)) == doctest::Approx(0.2).epsilon(1e-5));
    fs::remove_all(dir);
}

TEST_CASE("dmap convert MESH to .nvdb: the error is measured on the stored values, fp8 and fp16 included") {
    const fs::path dir = scratch("dmap_test_mesh_nvdb");
    const std::string bunny = std::string(DMAP_SCENES_DIR) + "/bunny.ply";
    std::map<std::string, nlohmann::json> err;
    for (const char* enc : {"float", "fp16", "fp8"}) {
        const fs::path rep = dir / (std::string(enc) + ".json");
        const Run r = runDmap(bunny + " -o " + (dir / (std::string(enc) + ".nvdb")).string() +
                                  " --resolution 64 --encoding " + enc + " --report " + rep.string() + " --quiet",
                              dir);
        REQUIRE(r.status == 0);
        std::ifstream is(rep);
        err[enc] = nlohmann::json::parse(is)["grids"][0]["error"];
        REQUIRE_MESSAGE(err[enc].is_object(), enc);
        CHECK(err[enc]["samples"].get<int>() >= 10000);
        CHECK(err[enc]["sign_agreement"].get<double>() > 0.999);
    }
    const double f = err["float"]["max_abs_voxels"], h = err["fp16"]["max_abs_voxels"], q = err["fp8"]["max_abs_voxels"];
    CHECK(f < 1e-3);
    CHECK(h > f);
    CHECK(q > h);
    CHECK(q < 3.0 * 2.0 / 255.0 + 1e-3); // fp8's quantum: the band's 2 x 3 voxels in 255 steps
    // A half .vdb: measured on the half values it stores, within half's 2^-11 w.
    const fs::path rh = dir / "half.json";
    REQUIRE(runDmap(bunny + " -o " + (dir / "half.vdb").string() + " --resolution 64 --encoding half --report " + rh.string() +
                        " --quiet",
                    dir)
                .status == 0);
    std::ifstream ish(rh);
    const double hv = nlohmann::json::parse(ish)["grids"][0]["error"]["max_abs_voxels"];
    CHECK(hv > f);
    CHECK(hv <= 3.0 / 2048.0 + 1e-6);
    fs::remove_all(dir);
}

TEST_CASE("dmap convert MESH: bad input exits 1, names the file and the problem, writes nothing") {
    const fs::path dir = scratch("dmap_test_mesh_bad");
    struct Case {
        std::string file, content, expect;
    };
    std::string stl(80, '\0');
    const uint32_t n = 5;
    stl.append(reinterpret_cast<const char*>(&n), 4);
    stl.append(size_t(50 * 3), '\0'); // 3 triangles' worth of bytes for a count of 5
    std::string nanPly = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                         "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    const float nanv = std::nanf(""), coords[9] = {nanv, 0, 0, 1, 0, 0, 0, 1, 0};
    nanPly.append(reinterpret_cast<const char*>(coords), sizeof coords);
    const unsigned char three = 3;
    const int32_t idx[3] = {0, 1, 2};
    nanPly.append(reinterpret_cast<const char*>(&three), 1);
    nanPly.append(reinterpret_cast<const char*>(idx), sizeof idx);
    const std::vector<Case> cases = {
        {"empty.obj", "", "empty"},
        {"nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"},
        {"nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"},
        {"inf.off", "OFF\n3 1 0\n0 0 0\ninf 0 0\n0 1 0\n3 0 1 2\n", "non-finite"},
        {"nan.ply", nanPly, "non-finite"},
        {"range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "out of range"},
        {"range.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n",
         "out of range"},
        {"count.stl", stl, "binary STL header gives 5 triangles"},
        {"garbage.ply.gz", "this is not gzip data", ""},
    };
    for (const auto& c : cases) {
        CAPTURE(c.file);
        const fs::path in = dir / c.file, out = dir / (c.file + ".vdb");
        writeText(in, c.content);
        const Run r = runDmap(in.string() + " -o " + out.string() + " --voxel-size 0.1", dir);
        CHECK(r.status == 1);
        CHECK(r.err.find(c.file) != std::string::npos);
        CHECK(r.err.find(c.expect) != std::string::npos);
        CHECK_FALSE(fs::exists(out));
    }
    // A band that needs more memory than the machine has: refused before allocating,
    // and an earlier output file is left untouched.
    const std::string cube = std::string(DMAP_SCENES_DIR) + "/fig4_polygon_cube.obj";
    const fs::path out = dir / "keep.vdb";
    writeText(out, "earlier");
    const Run r = runDmap(cube + " -o " + out.string() + " --voxel-size 0.0001", dir);
    CHECK(r.status == 1);
    CHECK(r.err.find("fig4_polygon_cube.obj") != std::string::npos);
    CHECK(r.err.find("memory") != std::string::npos);
    std::ifstream is(out);
    std::string kept;
    is >> kept;
    CHECK(kept == "earlier");
    fs::remove_all(dir);
}
