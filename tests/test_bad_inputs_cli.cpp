// The bad-input corpus (tests/bad_inputs: files/ and cases.json, written by
// make_corpus.py): every file is refused with exit 1 and a message naming the input
// and the problem; no output is created, an output that existed is left byte for
// byte, and no temporary is left behind.
#include "cli_util.h"

#include <doctest/doctest.h>

#include <filesystem>
#include <set>

using dmap::test::readJson;
using dmap::test::readText;
using dmap::test::TempDir;
using dmap::test::writeText;

namespace {

std::set<std::string> entries(const std::filesystem::path& dir) {
    std::set<std::string> s;
    for (const auto& e : std::filesystem::directory_iterator(dir)) s.insert(e.path().filename().string());
    return s;
}

} // namespace

TEST_CASE("every file of the bad-input corpus is refused cleanly") {
    const std::filesystem::path corpus = std::filesystem::path(DMAP_TESTS_DIR) / "bad_inputs";
    const auto cases = readJson((corpus / "cases.json").string());
    REQUIRE(cases.size() >= 100);
    std::set<std::string> formats;
    size_t index = 0;
    for (const auto& c : cases) {
        const std::string file = c["file"], command = c["command"], out = c["output"];
        CAPTURE(file);
        TempDir t;
        std::filesystem::copy_file(corpus / "files" / file, t.path / file);
        formats.insert(std::filesystem::path(file).extension().string());
        // Every other case has an output from an earlier run, which must survive.
        const bool existing = !out.empty() && index++ % 2 == 0;
        const std::string output = t / ("out" + out);
        if (existing) writeText(output, "an earlier output\n");
        const auto before = entries(t.path);
        const std::string args = command + " " + t / file + (out.empty() ? "" : " -o " + output) + " " +
                                 c["args"].get<std::string>();
        const auto r = dmap::test::runProgram("timeout -s KILL 60", std::string(DMAP_EXE) + " " + args); // a hang fails, not stalls

        CHECK_MESSAGE(r.status == 1, r.output);
        CHECK_MESSAGE(r.output.find(c["expect"].get<std::string>()) != std::string::npos, r.output);
        CHECK_MESSAGE(r.output.find(c["names"].get<std::string>()) != std::string::npos, r.output);
        CHECK(r.output.find("internal error") == std::string::npos);
        CHECK(entries(t.path) == before); // nothing created, no temporary
        if (existing) CHECK(readText(output) == "an earlier output\n");
    }
    // Every input format is in the corpus.
    for (const char* ext : {".json", ".obj", ".ply", ".stl", ".off", ".om", ".gz", ".nii", ".nrrd", ".nhdr", ".raw", ".vdb", ".nvdb"})
        CHECK_MESSAGE(formats.count(ext) == 1, ext);
}
