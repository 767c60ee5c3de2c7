// Outputs are checked before the first byte is written: a run that cannot write
// every output writes none, and never overwrites an input or a device.
#include "cli_util.h"

#include <doctest/doctest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>

using dmap::test::fileCount;
using dmap::test::readText;
using dmap::test::runDmap;
using dmap::test::TempDir;
using dmap::test::writeText;

namespace {

const char* kBall = R"({"objects": [{"name": "ball", "source": {"sphere": {"radius": 2}}, "voxel_size": 0.5}],
  "camera": {"eye": [0, 0, 10], "look_at": [0, 0, 0]}, "image": {"width": 16, "height": 16}})";

/// Runs a command that must fail: exit 1, the expected words, nothing created or changed in dir.
void refused(const TempDir& t, const std::string& cmd, const std::string& words) {
    CAPTURE(cmd);
    const std::string scene = readText(t / "s.json");
    const size_t before = fileCount(t.path);
    const auto r = runDmap(cmd);
    CHECK(r.status == 1);
    CHECK_MESSAGE(r.output.find(words) != std::string::npos, r.output);
    CHECK(fileCount(t.path) == before);
    CHECK(readText(t / "s.json") == scene);
}

} // namespace

TEST_CASE("convert and render refuse bad outputs before any work, writing nothing") {
    TempDir t;
    writeText(t / "s.json", kBall);
    // A report into a missing folder: the grid is not written first.
    refused(t, "convert " + t / "s.json" + " -o " + t / "a.vdb --report " + t / "nodir/r.json", "nodir does not exist");
    refused(t, "render " + t / "s.json" + " -o " + t / "a.exr --report " + t / "nodir/r.json", "nodir does not exist");
    // A report or PNG naming the input scene, or the -o file.
    refused(t, "convert " + t / "s.json" + " -o " + t / "a.vdb --report " + t / "s.json", "is the input");
    refused(t, "render " + t / "s.json" + " -o " + t / "a.exr --report " + t / "s.json", "is the input");
    refused(t, "convert " + t / "s.json" + " -o " + t / "a.vdb --report " + t / "a.vdb", "is also -o's output");
    refused(t, "render " + t / "s.json" + " -o " + t / "a.exr --report " + t / "a.exr", "is also -o's output");
    // Outputs onto a device, a FIFO or a folder.
    refused(t, "convert " + t / "s.json" + " -o " + t / "a.vdb --report /dev/null", "is a device");
    REQUIRE(::mkfifo((t / "fifo.json").c_str(), 0600) == 0);
    refused(t, "render " + t / "s.json" + " -o " + t / "a.exr --report " + t / "fifo.json", "is a FIFO");
    std::filesystem::create_directory(t / "dir.json");
    refused(t, "convert " + t / "s.json" + " -o " + t / "a.vdb --report " + t / "dir.json", "is a folder");
    // A folder no one may write in (even root may not create files in /proc/1).
    refused(t, "render " + t / "s.json" + " -o " + t / "a.exr --png /proc/1/a.png", "is not writable");
    if (::geteuid() != 0) {
        std::filesystem::create_directory(t / "ro");
        ::chmod((t / "ro").c_str(), 0555);
        refused(t, "render " + t / "s.json" + " -o " + t / "a.exr --png " + t / "ro/a.png", "is not writable");
    }
    // A scene's mesh is an input too.
    writeText(t / "tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n");
    writeText(t / "m.json", R"({"objects": [{"name": "tet", "source": {"mesh": {"path": "tri.obj"}}, "voxel_size": 0.1}]})");
    refused(t, "convert " + t / "m.json" + " -o " + t / "a.vdb --report " + t / "tri.obj", "is the input");
    // And the good run writes both.
    const auto ok = runDmap("convert " + t / "s.json" + " -o " + t / "a.vdb --quiet --report " + t / "r.json");
    REQUIRE_MESSAGE(ok.status == 0, ok.output);
    CHECK(std::filesystem::exists(t / "a.vdb"));
    CHECK(std::filesystem::exists(t / "r.json"));
}
