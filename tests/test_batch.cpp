// Batch rendering in process: output patterns, frame ranges, shards, the
// animated camera and rigid object motion, and their scene-file keys.
#include "cli/batch.h"
#include "core/base/errors.h"
#include "core/scene/animation.h"
#include "vdbio/scene_file.h"

#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <functional>
#include <set>

using namespace dmap;
using namespace dmap::cli;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<Job> jobsOf(size_t inputs, int frames) {
    std::vector<Job> all;
    for (size_t i = 0; i < inputs; ++i)
        for (int f = 1; f <= frames; ++f) all.push_back(Job{i, f, "x", ""});
    return all;
}

bool throwsUserError(const std::function<void()>& f, const std::string& part) {
    try {
        f();
    } catch (const UserError& e) {
        return std::string(e.what()).find(part) != std::string::npos;
    }
    return false;
}

Scene parse(const std::string& text) { return parseSceneText(text, ".", "test.json"); }

} // namespace

TEST_CASE("output patterns expand {name}, {frame} and {frame:0Nd}; other braces are errors") {
    const OutputPattern p("out/{name}.{frame:04d}.exr", "-o");
    CHECK(p.expand("orbit", 7).string() == "out/orbit.0007.exr");
    CHECK(p.expand("orbit", 12345).string() == "out/orbit.12345.exr");
    CHECK(p.expand("orbit", -3).string() == "out/orbit.-0003.exr");
    CHECK(p.hasName());
    CHECK(p.hasFrame());
    CHECK(OutputPattern("f{frame}.exr", "-o").expand("a", 42).string() == "f42.exr");
    CHECK(OutputPattern("a{{b}}.exr", "-o").expand("n", 1).string() == "a{b}.exr");
    const OutputPattern literal("plain.exr", "-o");
    CHECK(!literal.hasFrame());
    CHECK(literal.expand("x", 9).string() == "plain.exr");
    CHECK(throwsUserError([] { OutputPattern("{frames}.exr", "-o"); }, "unknown field {frames}"));
    CHECK(throwsUserError([] { OutputPattern("{frame.exr", "-o"); }, "without its '}'"));
    CHECK(throwsUserError([] { OutputPattern("a}.exr", "-o"); }, "without its '{'"));
    CHECK(throwsUserError([] { OutputPattern("{frame:04x}.exr", "--png"); }, "--png"));
}

TEST_CASE("two jobs writing one file are refused with what the pattern misses") {
    std::vector<Job> jobs = jobsOf(1, 3);
    const OutputPattern noFrame("still.exr", "-o");
    for (auto& j : jobs) j.output = noFrame.expand("a", j.frame);
    CHECK(throwsUserError([&] { checkDistinctOutputs(jobs, {"a.json"}, noFrame, "-o"); }, "add {frame}"));
    std::vector<Job> two = jobsOf(2, 1);
    const OutputPattern noName("f{frame}.exr", "-o");
    for (auto& j : two) j.output = noName.expand("a", j.frame);
    CHECK(throwsUserError([&] { checkDistinctOutputs(two, {"a.json", "b.json"}, noName, "-o"); }, "add {name}"));
    const OutputPattern named("{name}.{frame}.exr", "-o");
    for (auto& j : two) j.output = named.expand("same", j.frame); // two inputs called same.*
    CHECK(throwsUserError([&] { checkDistinctOutputs(two, {"x/same.json", "y/same.json"}, named, "-o"); },
                          "same {name}"));
    std::vector<Job> ok = jobsOf(2, 3);
    for (auto& j : ok) j.output = named.expand(j.input ? "b" : "a", j.frame);
    checkDistinctOutputs(ok, {"a.json", "b.json"}, named, "-o"); // no throw
}

TEST_CASE("--frames parses single frames, ranges and steps, and refuses the rest") {
    const FrameSpec a = parseFrames("1-240");
    CHECK(a.start == 1);
    CHECK(a.end == 240);
    CHECK(a.step == 1);
    const FrameSpec b = parseFrames("10-20:5");
    CHECK(frameList(FrameRange{b.start, b.end, b.step}) == std::vector<int>{10, 15, 20});
    const FrameSpec c = parseFrames("7");
    CHECK(frameList(FrameRange{c.start, c.end, c.step}) == std::vector<int>{7});
    const FrameSpec d = parseFrames("-5--3");
    CHECK(frameList(FrameRange{d.start, d.end, d.step}) == std::vector<int>{-5, -4, -3});
    CHECK(throwsUserError([] { parseFrames("20-10"); }, "reversed"));
    CHECK(throwsUserError([] { parseFrames("1-10:0"); }, "step"));
    CHECK(throwsUserError([] { parseFrames("a-b"); }, "not a frame range"));
    CHECK(throwsUserError([] { parseFrames(""); }, "--frames"));
}

TEST_CASE("shards partition the jobs: every job in exactly one shard, whatever N") {
    const std::vector<Job> all = jobsOf(3, 16); // 48 jobs
    for (int n = 1; n <= 7; ++n) {
        std::multiset<std::pair<size_t, int>> seen;
        for (int i = 0; i < n; ++i)
            for (const Job& j : shardJobs(all, Shard{i, n})) seen.insert({j.input, j.frame});
        CHECK(seen.size() == all.size());
        for (const Job& j : all) CHECK(seen.count({j.input, j.frame}) == 1);
    }
    const Shard s = parseShard("2/5");
    CHECK(s.index == 2);
    CHECK(s.count == 5);
    CHECK(throwsUserError([] { parseShard("5/5"); }, "out of range"));
    CHECK(throwsUserError([] { parseShard("1"); }, "I/N"));
    CHECK(throwsUserError([] { parseShard("0/0"); }, "I/N"));
}

TEST_CASE("--shard slurm reads the job array's task id, minimum and count") {
    setenv("SLURM_ARRAY_TASK_ID", "7", 1);
    setenv("SLURM_ARRAY_TASK_MIN", "4", 1);
    setenv("SLURM_ARRAY_TASK_MAX", "9", 1);
    unsetenv("SLURM_ARRAY_TASK_COUNT");
    Shard s = parseShard("slurm");
    CHECK(s.index == 3);
    CHECK(s.count == 6);
    setenv("SLURM_ARRAY_TASK_COUNT", "6", 1);
    s = parseShard("slurm");
    CHECK(s.index == 3);
    CHECK(s.count == 6);
    setenv("SLURM_ARRAY_TASK_ID", "11", 1);
    CHECK(throwsUserError([] { parseShard("slurm"); }, "outside the array"));
    // A stepped range, --array=0-9:2: tasks 0, 2, 4, 6, 8 are shards 0..4 of 5.
    setenv("SLURM_ARRAY_TASK_MIN", "0", 1);
    setenv("SLURM_ARRAY_TASK_MAX", "8", 1);
    setenv("SLURM_ARRAY_TASK_COUNT", "5", 1);
    setenv("SLURM_ARRAY_TASK_STEP", "2", 1);
    for (int id = 0; id <= 8; id += 2) {
        setenv("SLURM_ARRAY_TASK_ID", std::to_string(id).c_str(), 1);
        s = parseShard("slurm");
        CHECK(s.index == id / 2);
        CHECK(s.count == 5);
    }
    // A list, --array=1,3,7 (3 tasks, not the range 1-7): refused, never a shard missed.
    unsetenv("SLURM_ARRAY_TASK_STEP");
    setenv("SLURM_ARRAY_TASK_MIN", "1", 1);
    setenv("SLURM_ARRAY_TASK_MAX", "7", 1);
    setenv("SLURM_ARRAY_TASK_COUNT", "3", 1);
    setenv("SLURM_ARRAY_TASK_ID", "3", 1);
    CHECK(throwsUserError([] { parseShard("slurm"); }, "not the range"));
    unsetenv("SLURM_ARRAY_TASK_ID");
    CHECK(throwsUserError([] { parseShard("slurm"); }, "SLURM_ARRAY_TASK_ID"));
    unsetenv("SLURM_ARRAY_TASK_MIN");
    unsetenv("SLURM_ARRAY_TASK_MAX");
    unsetenv("SLURM_ARRAY_TASK_COUNT");
}

TEST_CASE("an orbit's frame f lies at start_deg + degrees * (f - start) / (end - start + 1)") {
    CameraSpec c;
    c.orbit = CameraOrbit{Vec3d(1, 2, 3), Vec3d(0, 1, 0), 5.0, 0.0, 0.0, 360.0};
    const FrameRange r{1, 8, 1};
    for (int f = 1; f <= 8; ++f) {
        const CameraSpec at = cameraAtFrame(c, r, f);
        REQUIRE(at.eye);
        const Vec3d rel = *at.eye - Vec3d(1, 2, 3);
        CHECK(rel.length() == doctest::Approx(5.0).epsilon(1e-12));
        CHECK(rel[1] == doctest::Approx(0.0).epsilon(1e-12));
        // Angle 0 towards +z, counter-clockwise seen from +y (the axis' tip): +z, then +x.
        const double angle = 2.0 * kPi * (f - 1) / 8.0;
        CHECK(rel[2] == doctest::Approx(5.0 * std::cos(angle)).scale(5.0).epsilon(1e-12));
        CHECK(rel[0] == doctest::Approx(5.0 * std::sin(angle)).scale(5.0).epsilon(1e-12));
        CHECK(*at.lookAt == Vec3d(1, 2, 3));
        CHECK(at.up == Vec3d(0, 1, 0));
        CHECK(!at.animated());
    }
    // Elevation raises the eye towards the axis.
    c.orbit->elevationDeg = 30.0;
    const CameraSpec up = cameraAtFrame(c, r, 1);
    CHECK((*up.eye)[1] - 2.0 == doctest::Approx(5.0 * std::sin(kPi / 6.0)));
}

TEST_CASE("camera keys interpolate linearly or through every key, and hold outside") {
    CameraSpec c;
    c.keys = {CameraKey{10, Vec3d(0, 0, 10), Vec3d(0, 0, 0), std::nullopt, 40.0},
              CameraKey{20, Vec3d(10, 0, 10), std::nullopt, std::nullopt, std::nullopt},
              CameraKey{30, Vec3d(10, 0, 0), std::nullopt, std::nullopt, 60.0}};
    const FrameRange r{1, 40, 1};
    CHECK(*cameraAtFrame(c, r, 1).eye == Vec3d(0, 0, 10));   // held before the first key
    CHECK(*cameraAtFrame(c, r, 40).eye == Vec3d(10, 0, 0));  // held after the last
    CHECK(*cameraAtFrame(c, r, 15).eye == Vec3d(5, 0, 10));  // linear, halfway
    CHECK(cameraAtFrame(c, r, 25).fovDeg == doctest::Approx(50.0));
    CHECK(*cameraAtFrame(c, r, 25).lookAt == Vec3d(0, 0, 0)); // omitted values held
    c.interpolation = Interpolation::CatmullRom;
    for (int f : {10, 20, 30}) CHECK(*cameraAtFrame(c, r, f).eye == *c.keys[size_t(f / 10 - 1)].eye);
    const Vec3d mid = *cameraAtFrame(c, r, 15).eye;
    CHECK(mid[2] == doctest::Approx(10.625)); // a curve through the keys, not the chord (z = 10)
    CameraSpec noEye;
    noEye.keys = {CameraKey{1, std::nullopt, Vec3d(0, 0, 0), std::nullopt, std::nullopt}};
    CHECK(throwsUserError([&] { cameraAtFrame(noEye, r, 1); }, "no eye or look_at"));
}

TEST_CASE("rigid motion: keys of translate and rotation_deg about the pivot") {
    ObjectMotion m;
    m.keys = {MotionKey{1, Vec3d(0, 0, 0), Vec3d(0, 0, 0)}, MotionKey{11, Vec3d(10, 0, 0), Vec3d(0, 0, 90)}};
    const Vec3d pivot(1, 0, 0);
    const RigidMotion at1 = motionAtFrame(m, 1, pivot);
    CHECK(at1.identity());
    const RigidMotion at11 = motionAtFrame(m, 11, pivot);
    // (2, 0, 0): 1 from the pivot along +x, turned 90 degrees about z -> (1, 1, 0), then + (10, 0, 0).
    const Vec3d p = at11.rotation * Vec3d(2, 0, 0) + at11.translation;
    CHECK(p[0] == doctest::Approx(11.0));
    CHECK(p[1] == doctest::Approx(1.0));
    CHECK(p[2] == doctest::Approx(0.0).scale(1.0));
    const RigidMotion at6 = motionAtFrame(m, 6, pivot);
    const Vec3d q = at6.rotation * pivot + at6.translation; // the pivot only moves by translate
    CHECK(q[0] == doctest::Approx(6.0));
    CHECK(q[1] == doctest::Approx(0.0).scale(1.0));
}

TEST_CASE("scene files: frames, orbit, keys and motion are read strictly") {
    const Scene s = parse(R"({"frames": {"start": 1, "end": 24, "step": 2},
        "camera": {"fov": 40, "orbit": {"center": [0, 0, 0], "axis": [0, 1, 0], "radius": 3,
                                         "elevation_deg": 20, "start_deg": 10, "degrees": 180}},
        "objects": [{"source": {"sphere": {"radius": 1}},
                     "motion": {"keys": [{"frame": 1, "translate": [0, 0, 0]},
                                         {"frame": 24, "translate": [1, 0, 0], "rotation_deg": [0, 45, 0]}],
                                "interpolation": "catmull-rom", "pivot": [0, 0, 0]}}]})");
    REQUIRE(s.frames);
    CHECK(frameList(*s.frames).size() == 12);
    REQUIRE(s.camera);
    REQUIRE(s.camera->orbit);
    CHECK(s.camera->orbit->radius == 3.0);
    CHECK(s.camera->orbit->startDeg == 10.0);
    CHECK(s.objects[0].motion.keys.size() == 2);
    CHECK(s.objects[0].motion.interpolation == Interpolation::CatmullRom);
    const Scene k = parse(R"({"camera": {"keys": [{"frame": 1, "eye": [0, 0, 5], "look_at": [0, 0, 0]},
                                                 {"frame": 9, "eye": [5, 0, 0]}], "interpolation": "linear"},
                              "objects": [{"source": {"sphere": {"radius": 1}}}]})");
    CHECK(k.camera->keys.size() == 2);
    auto fails = [](const std::string& text, const std::string& part) {
        return throwsUserError([&] { parse(text); }, part);
    };
    const std::string obj = R"("objects": [{"source": {"sphere": {"radius": 1}}}])";
    CHECK(fails(R"({"frames": {"start": 5, "end": 1}, )" + obj + "}", "reversed"));
    CHECK(fails(R"({"frames": {"start": 1, "end": 5, "step": 0}, )" + obj + "}", "/frames/step"));
    CHECK(fails(R"({"camera": {"keys": [{"frame": 3, "eye": [0,0,1], "look_at": [0,0,0]}, {"frame": 3}]}, )" + obj + "}",
                "key frames must increase"));
    CHECK(fails(R"({"camera": {"keys": [], "orbit": {"radius": 1}}, )" + obj + "}", "not both"));
    CHECK(fails(R"({"camera": {"orbit": {"radius": 0}}, )" + obj + "}", "/camera/orbit/radius"));
    CHECK(fails(R"({"camera": {"orbit": {"radius": 1, "speed": 2}}, )" + obj + "}", "unknown key \"speed\""));
    CHECK(fails(R"({"camera": {"eye": [0,0,1], "orbit": {"radius": 1}}, )" + obj + "}", "takes its eye"));
    CHECK(fails(R"({"camera": {"interpolation": "linear"}, )" + obj + "}", "camera \"keys\" only"));
    CHECK(fails(R"({"objects": [{"source": {"sphere": {"radius": 1}}, "motion": {"keys": [{"translate": [1,0,0]}]}}]})",
                "needs a \"frame\""));
}
