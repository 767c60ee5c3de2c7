// dmap render through the program: EXR channels and attributes, PNG preview,
// report fields, bad input refused with nothing written.
#include "cli_util.h"

#include "vdbio/exr_io.h"
#include "vdbio/png_io.h"

#include <doctest/doctest.h>

#include <cmath>

using dmap::test::runDmap;
using dmap::test::TempDir;

namespace {

void writeText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

const char* kSphereScene = R"({
  "objects": [ { "name": "ball", "source": { "sphere": { "center": [0, 0, 0], "radius": 6 } }, "voxel_size": 0.5 } ],
  "camera": { "eye": [0, 0, 30], "look_at": [0, 0, 0], "fov": 30 },
  "image": { "width": 48, "height": 32 }
})";

} // namespace

TEST_CASE("dmap render writes EXR with AOVs and attributes, a PNG and a report") {
    TempDir tmp;
    writeText(tmp / "s.json", kSphereScene);
    const auto r = runDmap("render " + tmp / "s.json" + " -o " + tmp / "s.exr" + " --png " + tmp / "s.png" +
                           " --aov depth,normal,error,irregular --report " + tmp / "r.json" + " --quiet");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto ex = dmap::readExr(tmp / "s.exr");
    CHECK(ex.width == 48);
    CHECK(ex.height == 32);
    for (const char* c : {"R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "dmap_error.V", "dmap_irregular.V"})
        CHECK_MESSAGE(ex.channels.count(c) == 1, c);
    CHECK(ex.channelIsHalf.at("R"));
    CHECK_FALSE(ex.channelIsHalf.at("Z"));
    CHECK(ex.strings.at("dmapVersion") == DMAP_VERSION);
    CHECK(ex.strings.at("dmapCamera").find("eye=0,0,30") != std::string::npos);
    CHECK(ex.ints.at("samples") == 1);
    CHECK(ex.floats.count("renderTime") == 1);
    // Centre pixel: the sphere's front at z = 6 seen from z = 30.
    const size_t c = size_t(16) * 48 + 24;
    CHECK(std::abs(ex.channels.at("Z")[c] - 24.0f) < 0.05f); // pixel centre 0.7 px off the axis
    CHECK(ex.channels.at("N.Z")[c] > 0.99f);
    for (const auto& [name, v] : ex.channels)
        for (float x : v) REQUIRE_MESSAGE(std::isfinite(x), name);
    int w = 0, h = 0;
    const auto png = dmap::readPng(tmp / "s.png", w, h);
    CHECK(w == 48);
    CHECK(h == 32);
    CHECK(png[4 * c + 3] == 255);
    CHECK(png[3] == 0); // corner: background, transparent
    std::ifstream rf(tmp / "r.json");
    const auto rep = nlohmann::json::parse(rf);
    for (const char* k : {"seconds", "width", "height", "samples", "rays", "rays_per_second", "objects"}) CHECK(rep.contains(k));
    CHECK(rep["rays"] == 48 * 32);
    const auto& o = rep["objects"][0];
    CHECK(o["name"] == "ball");
    CHECK(o["hits"].get<long>() > 100);
    CHECK(o["normal_error_deg"]["mean"].get<double>() < 0.5);
    CHECK(o["hit_error_voxels"]["max"].get<double>() < 0.05);
    CHECK(o["irregular_fraction"].get<double>() == 0.0);
    CHECK(ex.channels.at("Z")[0] == 1e10f); // a corner misses: the documented far value, not 0
}

TEST_CASE("EXR camera attributes map world points to their pixels; planar and ray depth") {
    TempDir tmp;
    writeText(tmp / "s.json", kSphereScene);
    for (const char* projection : {"perspective", "orthographic"}) {
        CAPTURE(projection);
        for (const char* depth : {"ray", "planar"}) {
            CAPTURE(depth);
            const auto r = runDmap("render " + tmp / "s.json" + " -o " + tmp / "m.exr --res 64x40 --eye 3,2,30 --look-at 0.5,0,0 --up 0,1,0 "
                                   "--fov 30 --ortho-width 20 --aov depth --quiet --projection " + projection + " --depth " + depth);
            REQUIRE_MESSAGE(r.status == 0, r.output);
            const auto ex = dmap::readExr(tmp / "m.exr");
            REQUIRE(ex.matrices.count("worldToCamera") == 1);
            REQUIRE(ex.matrices.count("worldToNDC") == 1);
            const auto& c = ex.matrices.at("worldToCamera");
            const auto& n = ex.matrices.at("worldToNDC");
            auto apply = [](const std::array<float, 16>& m, const double p[3], double out[4]) { // row vector times M
                for (int j = 0; j < 4; ++j) out[j] = p[0] * m[j] + p[1] * m[4 + j] + p[2] * m[8 + j] + m[12 + j];
            };
            // The eye is the camera-space origin; look-at lies on +z at the eye distance.
            const double eye[3] = {3, 2, 30}, at[3] = {0.5, 0, 0};
            double q[4];
            apply(c, eye, q);
            CHECK(std::abs(q[0]) + std::abs(q[1]) + std::abs(q[2]) < 1e-4);
            apply(c, at, q);
            CHECK(q[2] == doctest::Approx(std::sqrt(2.5 * 2.5 + 4 + 900)).epsilon(1e-5));
            // Every pixel whose centre hits: its depth puts a world point on the sphere
            // (radius 6) that worldToNDC maps back to the pixel centre.
            int checked = 0;
            const auto& z = ex.channels.at("Z");
            for (int y = 0; y < 40; y += 3)
                for (int x = 0; x < 64; x += 3) {
                    const float d = z[size_t(y) * 64 + x];
                    if (d == 1e10f) continue;
                    // The pixel centre's point at depth d, in camera space (fov 30 across the width).
                    const double ndcX = (x + 0.5) / 64.0, ndcY = (y + 0.5) / 40.0;
                    double cx, cy, cz;
                    if (std::string(projection) == "perspective") {
                        const double th = std::tan(15.0 * M_PI / 180.0), thY = th * 40.0 / 64.0;
                        const double dx = (2 * ndcX - 1) * th, dy = (1 - 2 * ndcY) * thY; // camera-space direction (dx, dy, 1)
                        const double len = std::sqrt(dx * dx + dy * dy + 1);
                        const double t = std::string(depth) == "planar" ? d : d / len; // along z
                        cx = dx * t, cy = dy * t, cz = t;
                    } else {
                        cx = (ndcX - 0.5) * 20.0, cy = (0.5 - ndcY) * 20.0 * 40.0 / 64.0, cz = d;
                    }
                    // Camera space to world: the rows of worldToCamera's rotation are the axes.
                    double w[3];
                    for (int i = 0; i < 3; ++i) w[i] = eye[i] + cx * c[4 * i + 0] + cy * c[4 * i + 1] + cz * c[4 * i + 2];
                    CHECK(std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) == doctest::Approx(6.0).epsilon(0.01));
                    apply(n, w, q);
                    CHECK(q[0] / q[3] == doctest::Approx(ndcX).epsilon(1e-4));
                    CHECK(q[1] / q[3] == doctest::Approx(ndcY).epsilon(1e-4));
                    ++checked;
                }
            CHECK(checked > 20);
        }
    }
}

TEST_CASE("dmap render --float, --samples, orthographic flags and a .vdb input") {
    TempDir tmp;
    writeText(tmp / "s.json", kSphereScene);
    REQUIRE(runDmap("convert " + tmp / "s.json" + " -o " + tmp / "s.vdb --quiet").status == 0);
    const auto r = runDmap("render " + tmp / "s.vdb" + " -o " + tmp / "v.exr --float --samples 4 --res 20x10 "
                           "--projection orthographic --ortho-width 16 --eye 0,0,40 --look-at 0,0,0 --quiet --report " + tmp / "r.json");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto ex = dmap::readExr(tmp / "v.exr");
    CHECK_FALSE(ex.channelIsHalf.at("R"));
    CHECK(ex.width == 20);
    CHECK(ex.ints.at("samples") == 4);
    std::ifstream rf(tmp / "r.json");
    const auto rep = nlohmann::json::parse(rf);
    CHECK(rep["rays"] == 800);
    CHECK(rep["objects"][0]["normal_error_deg"].is_object()); // the file's dmap:reference names the sphere
    // Its leaves decode as rays reach them: the side facing the camera only.
    const auto& leaves = rep["objects"][0]["leaves"];
    REQUIRE(leaves.is_object());
    CHECK(leaves["decoded"].get<long>() > 0);
    CHECK(leaves["decoded"].get<long>() < leaves["total"].get<long>());
    const auto d = runDmap("render " + tmp / "s.vdb" + " -o " + tmp / "d.exr --res 20x10 --debug-pixel 10,5");
    CHECK(d.status == 0);
    CHECK(d.output.find("hit ") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(tmp / "d.exr"));
}

TEST_CASE("dmap render refuses bad input and leaves nothing behind") {
    TempDir tmp;
    writeText(tmp / "s.json", kSphereScene);
    writeText(tmp / "old.exr", "previous");
    struct Case { std::string args, needle; };
    const std::vector<Case> cases = {
        {tmp / "s.json" + " -o " + tmp / "old.exr --res 0x10", "--res"},
        {tmp / "s.json" + " -o " + tmp / "old.exr --res 320x240x", "--res"},
        {tmp / "s.json" + " -o " + tmp / "old.exr --res 1e2x64", "--res"},
        {tmp / "s.json" + " -o " + tmp / "old.exr --res 64x-64", "--res"},
        {tmp / "s.json" + " -o " + tmp / "old.exr --aov colour", "--aov"},
        {tmp / "s.json" + " -o " + tmp / "old.exr --fov 200", "fov"},
        {tmp / "s.json" + " -o " + tmp / "old.exr --eye 0,0,0 --look-at 0,0,0", "same point"},
        {tmp / "s.json" + " -o " + tmp / "out.png", ".exr"},
        {tmp / "missing.vdb" + " -o " + tmp / "old.exr", "no such file"},
        {tmp / "s.json" + " -o " + tmp / "nofolder/x.exr", "does not exist"},
        {tmp / "s.json" + " -o " + tmp / "old.exr --res 65536x65536", "memory"}, // refused before allocating
    };
    for (const auto& c : cases) {
        const auto r = runDmap("render " + c.args);
        CHECK_MESSAGE(r.status == 1, c.args, r.output);
        CHECK_MESSAGE(r.output.find(c.needle) != std::string::npos, r.output);
    }
    std::ifstream in(tmp / "old.exr");
    std::string s;
    std::getline(in, s);
    CHECK(s == "previous");
    int n = 0;
    for (const auto& e : std::filesystem::directory_iterator(tmp.path)) (void)e, ++n;
    CHECK(n == 2); // s.json and old.exr only: no temporaries left
}

TEST_CASE("dmap render: thread count and malloc tunables change no pixel") {
    // All cores, one thread (no workers), and glibc's malloc with huge pages.
    TempDir tmp;
    writeText(tmp / "s.json", kSphereScene);
    REQUIRE(runDmap("convert " + tmp / "s.json" + " -o " + tmp / "s.vdb --quiet").status == 0);
    const std::string args = " --float --aov depth,normal --res 96x64 --eye 3,4,25 --look-at 0,0,0 --fov 35 --quiet";
    const auto a = runDmap("render " + tmp / "s.vdb" + " -o " + tmp / "a.exr" + args);
    const auto b = runDmap("--threads 1 render " + tmp / "s.vdb" + " -o " + tmp / "b.exr" + args);
    const auto c = dmap::test::runProgram("env GLIBC_TUNABLES=glibc.malloc.hugetlb=1 " + std::string(DMAP_EXE),
                                          "render " + tmp / "s.vdb" + " -o " + tmp / "c.exr" + args);
    REQUIRE_MESSAGE(a.status == 0, a.output);
    REQUIRE_MESSAGE(b.status == 0, b.output);
    REQUIRE_MESSAGE(c.status == 0, c.output);
    const auto ea = dmap::readExr(tmp / "a.exr"), eb = dmap::readExr(tmp / "b.exr"), ec = dmap::readExr(tmp / "c.exr");
    size_t hits = 0;
    for (const auto& [name, v] : ea.channels) {
        REQUIRE(eb.channels.count(name) == 1);
        REQUIRE(ec.channels.count(name) == 1);
        CHECK_MESSAGE(v == eb.channels.at(name), name);
        CHECK_MESSAGE(v == ec.channels.at(name), name);
        if (name == "A")
            for (float x : v) hits += x > 0.5f;
    }
    CHECK(hits > 500); // the sphere covers a good part of the image
}
