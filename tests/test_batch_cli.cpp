// dmap render as a batch: many frames and inputs in one process, patterns,
// shards, --skip-existing, signals, and the batch report.
#include "cli_util.h"

#include "vdbio/exr_io.h"

#include <doctest/doctest.h>

#include <chrono>
#include <csignal>
#include <cmath>
#include <set>
#include <thread>

#include <sys/wait.h>
#include <unistd.h>

using namespace dmap;
using namespace dmap::test;

namespace {

/// A small orbiting sphere (analytic: every frame's errors are measured).
std::string orbitScene(int frames, int width = 64, int height = 48) {
    return R"({"frames": {"start": 1, "end": )" + std::to_string(frames) + R"(},
  "camera": {"fov": 40, "orbit": {"center": [0, 0, 0], "axis": [0, 1, 0], "radius": 4, "elevation_deg": 15}},
  "image": {"width": )" + std::to_string(width) + R"(, "height": )" + std::to_string(height) + R"(},
  "objects": [{"name": "ball", "voxel_size": 0.05,
               "source": {"box": {"center": [0, 0, 0], "size": [1.2, 0.8, 1.0]}}}]})";
}

/// The EXRs hold the same pixel values, channel by channel.
bool samePixels(const std::string& a, const std::string& b) {
    const ExrContents x = readExr(a), y = readExr(b);
    return x.width == y.width && x.height == y.height && x.channels == y.channels;
}

} // namespace

TEST_CASE("an orbit renders every frame in one process, each equal to its own single render") {
    TempDir t;
    writeText(t / "orbit.json", orbitScene(6));
    const auto r = runDmap("render " + t / "orbit.json" + " -o '" + t / "f.{frame:03d}.exr" + "' --report " + t / "r.json");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    for (int f = 1; f <= 6; ++f) CHECK(std::filesystem::exists(t / ("f.00" + std::to_string(f) + ".exr")));
    const auto rep = readJson(t / "r.json");
    CHECK(rep["batch"] == true);
    CHECK(rep["inputs"].size() == 1); // built once
    REQUIRE(rep["frames"].size() == 6);
    CHECK(rep["totals"]["frames"] == 6);
    CHECK(rep["totals"]["skipped"] == 0);
    for (const auto& fr : rep["frames"]) {
        CHECK(fr["rays"] == 64 * 48);
        CHECK(fr["objects"][0]["hits"].get<long long>() > 0);
        CHECK(fr["objects"][0]["hit_error_voxels"]["max"].get<double>() < 0.01);
    }
    // Frames differ (the camera moves; 180 degrees apart the box looks the same)
    // but frame 4 alone is frame 4 of the batch.
    CHECK(!samePixels(t / "f.001.exr", t / "f.002.exr"));
    CHECK(samePixels(t / "f.001.exr", t / "f.004.exr"));
    const auto one = runDmap("render " + t / "orbit.json" + " -o " + t / "alone.exr" + " --frames 4 --quiet");
    REQUIRE_MESSAGE(one.status == 0, one.output);
    CHECK(samePixels(t / "f.004.exr", t / "alone.exr"));
    // In a log (stderr not a terminal): one line per frame.
    size_t lines = 0;
    for (size_t p = r.output.find("dmap render: frame "); p != std::string::npos; p = r.output.find("dmap render: frame ", p + 1))
        ++lines;
    CHECK(lines == 6);
}

TEST_CASE("several inputs per process, named by {name}; bad batches write nothing") {
    TempDir t;
    writeText(t / "a.json", orbitScene(2));
    writeText(t / "b.json", orbitScene(3));
    const auto r = runDmap("render " + t / "a.json " + t / "b.json" + " -o '" + t / "{name}_{frame}.exr" + "' --quiet");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    for (const char* f : {"a_1", "a_2", "b_1", "b_2", "b_3"}) CHECK(std::filesystem::exists(t / (std::string(f) + ".exr")));

    TempDir u;
    writeText(u / "a.json", orbitScene(3));
    std::filesystem::create_directories(u.path / "x");
    writeText(u / "x/a.json", orbitScene(3));
    auto bad = [&](const std::string& args, const std::string& message) {
        const size_t before = fileCount(u.path);
        const auto b = runDmap("render " + args);
        CHECK_MESSAGE(b.status == 1, args << "\n" << b.output);
        CHECK_MESSAGE(b.output.find(message) != std::string::npos, args << "\n" << b.output);
        CHECK(fileCount(u.path) == before);
    };
    bad(u / "a.json" + " -o " + u / "still.exr", "add {frame}");
    bad(u / "a.json " + u / "x/a.json" + " -o '" + u / "{name}.{frame}.exr" + "'", "same {name}");
    bad(u / "a.json" + " -o '" + u / "{frame}.exr" + "' --frames 9-3", "reversed");
    bad(u / "a.json" + " -o '" + u / "{frame}.exr" + "' --shard 4/4", "out of range");
    bad(u / "a.json" + " -o '" + u / "nowhere/{frame}.exr" + "'", "does not exist");
    bad(u / "a.json" + " -o '" + u / "{fram}.exr" + "'", "unknown field");
}

TEST_CASE("shards split the frames; together they render each frame once") {
    TempDir t;
    writeText(t / "orbit.json", orbitScene(5));
    for (int i = 0; i < 3; ++i) {
        const auto r = runDmap("render " + t / "orbit.json" + " -o '" + t / "s{frame}.exr" + "' --quiet --shard " +
                               std::to_string(i) + "/3 --report " + t / ("r" + std::to_string(i) + ".json"));
        REQUIRE_MESSAGE(r.status == 0, r.output);
    }
    std::multiset<int> frames;
    for (int i = 0; i < 3; ++i) {
        const auto rep = readJson(t / ("r" + std::to_string(i) + ".json"));
        for (const auto& f : rep["frames"]) frames.insert(f["frame"].get<int>());
    }
    CHECK(frames == std::multiset<int>{1, 2, 3, 4, 5});
    CHECK(fileCount(t.path) == 1 + 5 + 3);
}

TEST_CASE("--skip-existing keeps complete frames and renders missing or corrupt ones again") {
    TempDir t;
    writeText(t / "orbit.json", orbitScene(4));
    const std::string pattern = " -o '" + t / "k{frame}.exr" + "'";
    REQUIRE(runDmap("render " + t / "orbit.json" + pattern + " --quiet").status == 0);
    const auto kept = std::filesystem::last_write_time(t / "k1.exr");
    std::filesystem::remove(t / "k2.exr");
    const std::string good = readText(t / "k3.exr");
    writeText(t / "good3.exr", good);
    writeText(t / "k3.exr", good.substr(0, good.size() / 2)); // truncated
    const auto r = runDmap("render " + t / "orbit.json" + pattern + " --skip-existing --report " + t / "r.json");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto rep = readJson(t / "r.json");
    CHECK(rep["totals"]["frames"] == 2);
    CHECK(rep["totals"]["skipped"] == 2);
    CHECK(std::filesystem::last_write_time(t / "k1.exr") == kept);
    CHECK(samePixels(t / "k3.exr", t / "good3.exr"));
    CHECK(std::filesystem::exists(t / "k2.exr"));
}


TEST_CASE("SIGTERM or SIGINT mid-batch: finished frames stay, no partial file, 143 / 130; a rerun completes") {
    TempDir t;
    writeText(t / "orbit.json", orbitScene(400, 320, 240));
    for (const int sig : {SIGTERM, SIGINT}) {
        const std::string prefix = sig == SIGTERM ? "g" : "i";
        const pid_t pid = dmap::test::spawnDmap({"render", t / "orbit.json", "-o", t / (prefix + "{frame:04d}.exr"), "--quiet"});
        REQUIRE(pid > 0);
        const auto t0 = std::chrono::steady_clock::now();
        while (!std::filesystem::exists(t / (prefix + "0003.exr")) &&
               std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        ::kill(pid, sig);
        int status = 0;
        REQUIRE(::waitpid(pid, &status, 0) == pid);
        REQUIRE(WIFEXITED(status));
        CHECK(WEXITSTATUS(status) == 128 + sig);
        CHECK(!dmap::test::hasTemporaries(t.path));
    }
    size_t done = 0;
    for (const auto& e : std::filesystem::directory_iterator(t.path)) {
        if (e.path().extension() != ".exr") continue;
        CHECK_NOTHROW(readExr(e.path())); // every file left is complete
        done += e.path().filename().string()[0] == 'g';
    }
    CHECK(done >= 3);
    CHECK(done < 400);
    const auto r = runDmap("render " + t / "orbit.json" + " -o '" + t / "g{frame:04d}.exr" + "' --frames 1-12 --skip-existing --quiet --report " +
                           t / "r.json");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    CHECK(readJson(t / "r.json")["totals"]["skipped"].get<size_t>() == std::min<size_t>(done, 12));
    for (int f = 1; f <= 12; ++f) {
        char name[32];
        std::snprintf(name, sizeof name, "g%04d.exr", f);
        CHECK(std::filesystem::exists(t.path / name));
    }
}

TEST_CASE("a moving object is rendered through its moved map: errors stay those of the rest pose") {
    TempDir t;
    // A sphere moved by an exact number of voxels renders as the sphere built there.
    writeText(t / "moving.json", R"({"frames": {"start": 1, "end": 2},
      "camera": {"eye": [0, 0, 6], "look_at": [0, 0, 0], "fov": 40}, "image": {"width": 96, "height": 72},
      "objects": [{"name": "ball", "voxel_size": 0.0625, "source": {"sphere": {"center": [0, 0, 0], "radius": 1}},
                   "motion": {"keys": [{"frame": 1, "translate": [0, 0, 0]}, {"frame": 2, "translate": [0.5, 0.25, 0]}]}}]})");
    writeText(t / "moved.json", R"({"camera": {"eye": [0, 0, 6], "look_at": [0, 0, 0], "fov": 40},
      "image": {"width": 96, "height": 72},
      "objects": [{"name": "ball", "voxel_size": 0.0625, "source": {"sphere": {"center": [0.5, 0.25, 0], "radius": 1}}}]})");
    const auto r = runDmap("render " + t / "moving.json" + " -o '" + t / "m{frame}.exr" + "' --quiet --report " + t / "r.json");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    REQUIRE(runDmap("render " + t / "moved.json" + " -o " + t / "ref.exr" + " --quiet").status == 0);
    const auto rep = readJson(t / "r.json");
    // The hit error of the moved frame is measured in the rest frame: as small as at rest.
    const double rest = rep["frames"][0]["objects"][0]["hit_error_voxels"]["max"].get<double>();
    const double moved = rep["frames"][1]["objects"][0]["hit_error_voxels"]["max"].get<double>();
    CHECK(rest < 0.05);
    CHECK(moved < 0.05);
    CHECK(moved == doctest::Approx(rest).epsilon(0.2));
    const ExrContents a = readExr(t / "m2.exr"), b = readExr(t / "ref.exr");
    double worst = 0.0;
    for (const char* ch : {"R", "G", "B", "A"})
        for (size_t i = 0; i < a.channels.at(ch).size(); ++i)
            worst = std::max(worst, double(std::abs(a.channels.at(ch)[i] - b.channels.at(ch)[i])));
    CHECK(worst < 2e-3);
    CHECK(!samePixels(t / "m1.exr", t / "m2.exr"));
}

TEST_CASE("convert as a batch: {name} outputs, shards that cover every input once, --skip-existing") {
    TempDir t;
    std::vector<std::string> inputs;
    for (int n = 0; n < 5; ++n) {
        const std::string p = t / ("shape" + std::to_string(n) + ".json");
        writeText(p, R"({"objects": [{"name": "s", "voxel_size": 0.1, "source": {"sphere": {"center": [0, 0, 0], "radius": )" +
                         std::to_string(0.5 + 0.1 * n) + "}}}]}");
        inputs.push_back(p);
    }
    std::string all;
    for (const auto& p : inputs) all += p + " ";
    std::filesystem::create_directories(t / "out");
    // Two shards of three: together every input once, each output the single conversion's.
    std::set<std::string> done;
    for (int i = 0; i < 3; ++i) {
        const auto r = runDmap("convert " + all + "-o '" + (t / "out/{name}.nvdb") + "' --shard " + std::to_string(i) +
                               "/3 --quiet --report " + (t / ("r" + std::to_string(i) + ".json")));
        REQUIRE_MESSAGE(r.status == 0, r.output);
        const auto rep = readJson(t / ("r" + std::to_string(i) + ".json"));
        CHECK(rep["batch"] == true);
        CHECK(rep["shard"]["jobs"] == 5);
        for (const auto& j : rep["jobs"]) {
            CHECK(done.insert(j["input"].get<std::string>()).second);
            CHECK(j["grids"][0]["active_voxels"].get<long>() > 100);
        }
        CHECK(rep["totals"]["converted"] == rep["jobs"].size());
    }
    CHECK(done.size() == 5);
    for (int n = 0; n < 5; ++n) {
        const std::string name = "shape" + std::to_string(n);
        REQUIRE(runDmap("convert " + inputs[size_t(n)] + " -o " + (t / (name + ".nvdb")) + " --quiet").status == 0);
        CHECK(readText(t / ("out/" + name + ".nvdb")) == readText(t / (name + ".nvdb")));
    }
    // --skip-existing: complete outputs stay, a damaged one is converted again.
    const std::string damaged = t / "out/shape2.nvdb";
    writeText(damaged, readText(damaged).substr(0, 100));
    const auto s = runDmap("convert " + all + "-o '" + (t / "out/{name}.nvdb") + "' --skip-existing --quiet --report " + (t / "s.json"));
    REQUIRE_MESSAGE(s.status == 0, s.output);
    const auto rs = readJson(t / "s.json");
    CHECK(rs["totals"]["converted"] == 1);
    CHECK(rs["totals"]["skipped"] == 4);
    CHECK(rs["jobs"][0]["input"] == inputs[2]);
    CHECK(readText(damaged) == readText(t / "shape2.nvdb"));
    // Two inputs and no {name}: refused before anything is written; so is {frame}.
    const size_t before = fileCount(t / "out");
    const auto bad = runDmap("convert " + all + "-o " + (t / "out/x.vdb"));
    CHECK(bad.status == 1);
    CHECK(bad.output.find("{name}") != std::string::npos);
    const auto frame = runDmap("convert " + inputs[0] + " -o '" + (t / "out/{frame}.vdb") + "'");
    CHECK(frame.status == 1);
    CHECK(frame.output.find("convert has no frames") != std::string::npos);
    // A missing input among them: exit 1 naming it, no output of the others written.
    const auto missing = runDmap("convert " + inputs[0] + " " + (t / "nope.json") + " -o '" + (t / "out/{name}.vdb") + "'");
    CHECK(missing.status == 1);
    CHECK(missing.output.find("nope.json") != std::string::npos);
    CHECK(fileCount(t / "out") == before);
    // One job's output is another's input: refused before either is converted.
    REQUIRE(runDmap("convert " + inputs[1] + " -o " + (t / "shape0_x.vdb") + " --quiet").status == 0);
    const std::string kept = readText(t / "shape0_x.vdb");
    const auto clash = runDmap("convert " + inputs[0] + " " + (t / "shape0_x.vdb") + " -o '" + (t / "{name}_x.vdb") + "'");
    CHECK(clash.status == 1);
    CHECK(clash.output.find("shape0_x.vdb") != std::string::npos);
    CHECK(readText(t / "shape0_x.vdb") == kept);
}
