// Faults around the program: a file-size limit hit while writing, two processes
// writing one output, signals during convert, memory limits. Each leaves either a
// complete valid output or none, and no temporary.
#include "cli_util.h"

#include "vdbio/vdb_file.h"

#include <doctest/doctest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <thread>

using dmap::test::hasTemporaries;
using dmap::test::runDmap;
using dmap::test::runProgram;
using dmap::test::spawnDmap;
using dmap::test::TempDir;
using dmap::test::writeText;

namespace {

std::string sphereScene(double radius) {
    return R"({"objects": [{"name": "ball", "source": {"sphere": {"radius": )" + std::to_string(radius) +
           R"(}}, "voxel_size": 1}]})";
}

/// Active voxels of the first grid of a .vdb (throws if the file is not a valid VDB).
openvdb::Index64 activeVoxels(const std::string& path) {
    dmap::initVdb();
    return dmap::readVdb(path).at(0)->activeVoxelCount();
}

int waitStatus(pid_t pid) {
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

} // namespace

TEST_CASE("faults: a file-size limit hit while writing is exit 1 with nothing left") {
    TempDir t;
    writeText(t / "s.json", sphereScene(60)); // a 1.3 MB .vdb, a 1.1 MB .nvdb
    // SIGXFSZ ignored, as a shell's trap "" does: writes then fail with EFBIG past 100 KiB.
    for (const std::string out : {"big.vdb", "big.nvdb", "big.exr"}) {
        CAPTURE(out);
        const std::string cmd = out == "big.exr" ? "render " + t / "s.json" + " -o " + t / out + " --res 1024x1024 --float --quiet"
                                                 : "convert " + t / "s.json" + " -o " + t / out + " --quiet";
        const auto r = runProgram("bash -c 'ulimit -f 100; trap \"\" XFSZ; exec \"$0\" \"$@\"' " + std::string(DMAP_EXE), cmd);
        CHECK(r.status == 1);
        CHECK_MESSAGE(r.output.find(out) != std::string::npos, r.output);
        CHECK(!std::filesystem::exists(t / out));
        CHECK(!hasTemporaries(t.path));
    }
}

TEST_CASE("faults: two processes writing one output leave one complete file") {
    TempDir t;
    writeText(t / "a.json", sphereScene(40));
    writeText(t / "b.json", sphereScene(41));
    REQUIRE(runDmap("convert " + t / "a.json" + " -o " + t / "a.vdb --quiet").status == 0);
    REQUIRE(runDmap("convert " + t / "b.json" + " -o " + t / "b.vdb --quiet").status == 0);
    const auto na = activeVoxels(t / "a.vdb"), nb = activeVoxels(t / "b.vdb");
    REQUIRE(na != nb);
    for (int round = 0; round < 3; ++round) {
        const pid_t pa = spawnDmap({"convert", t / "a.json", "-o", t / "same.vdb", "--quiet"});
        const pid_t pb = spawnDmap({"convert", t / "b.json", "-o", t / "same.vdb", "--quiet"});
        CHECK(waitStatus(pa) == 0);
        CHECK(waitStatus(pb) == 0);
        const auto n = activeVoxels(t / "same.vdb"); // a valid file, whole
        CHECK((n == na || n == nb));
        CHECK(!hasTemporaries(t.path));
    }
}

TEST_CASE("faults: SIGTERM and SIGINT during convert leave no temporary, exit 143 / 130") {
    TempDir t;
    writeText(t / "s.json", sphereScene(400)); // several seconds of work
    for (const int sig : {SIGTERM, SIGINT}) {
        for (const int delayMs : {200, 900}) {
            CAPTURE(sig);
            CAPTURE(delayMs);
            const pid_t pid = spawnDmap({"convert", t / "s.json", "-o", t / "out.vdb", "--quiet"});
            std::this_thread::sleep_for(std::chrono::milliseconds(delayMs));
            ::kill(pid, sig);
            const int status = waitStatus(pid);
            if (status == 0) { // finished first: then the file is whole
                CHECK(activeVoxels(t / "out.vdb") > 0);
                std::filesystem::remove(t / "out.vdb");
            } else {
                CHECK(status == 128 + sig);
                CHECK(!std::filesystem::exists(t / "out.vdb"));
            }
            CHECK(!hasTemporaries(t.path));
        }
    }
}

TEST_CASE("faults: under ulimit -v a request too large is refused with its estimate, exit 1, for every input kind") {
#ifdef __SANITIZE_ADDRESS__
    MESSAGE("skipped: AddressSanitizer's shadow memory does not fit under ulimit -v (the Release suite runs this)");
    return;
#endif
    TempDir t;
    writeText(t / "s.json", sphereScene(3000)); // ~450M voxels: far beyond 1 GB
    writeText(t / "small.json", sphereScene(20));
    REQUIRE(runDmap("convert " + t / "small.json" + " -o " + t / "small.vdb --quiet").status == 0);
    writeText(t / "tet.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n");
    std::string mask(32 * 32 * 32, '\0');
    for (size_t i = 0; i < mask.size(); ++i) mask[i] = char((i % 32 > 8 && i % 32 < 24) && (i / 32 % 32 > 8 && i / 32 % 32 < 24) && i / 1024 > 8 && i / 1024 < 24);
    writeText(t / "m.raw", mask);
    for (const std::string& cmd : {"convert " + t / "s.json" + " -o " + t / "x.vdb",                               // analytic
                                   "convert " + t / "tet.obj" + " -o " + t / "x.vdb --voxel-size 0.0001",         // mesh
                                   "convert " + t / "m.raw" + " -o " + t / "x.vdb --dims 32,32,32 --voxel-size 0.001", // mask
                                   "convert " + t / "small.vdb" + " -o " + t / "x.vdb --voxel-size 0.001",        // grid resampled
                                   "render " + t / "small.vdb" + " -o " + t / "x.exr --res 60000x60000"}) {         // render
        CAPTURE(cmd);
        const auto r = runProgram("bash -c 'ulimit -v 1000000; exec \"$0\" \"$@\"' " + std::string(DMAP_EXE), cmd + " --quiet");
        CHECK(r.status == 1);
        CHECK_MESSAGE(r.output.find("would need about") != std::string::npos, r.output);
        CHECK(r.output.find("ulimit -v") != std::string::npos);
        CHECK(!std::filesystem::exists(t / "x.vdb"));
        CHECK(!std::filesystem::exists(t / "x.exr"));
    }
}
