// dmap sweep: one CSV row per setting with real errors and costs, plots drawn.
#include "cli_util.h"

#include <doctest/doctest.h>

#include <cmath>
#include <map>
#include <sstream>

using namespace dmap::test;

namespace {

/// sweep.csv as rows of column -> text (the comment line skipped).
std::vector<std::map<std::string, std::string>> readCsv(const std::string& path) {
    std::istringstream in(readText(path));
    std::string line;
    std::vector<std::string> header;
    std::vector<std::map<std::string, std::string>> rows;
    auto split = [](const std::string& s) {
        std::vector<std::string> out;
        std::stringstream ss(s);
        std::string item;
        while (std::getline(ss, item, ',')) out.push_back(item);
        if (!s.empty() && s.back() == ',') out.push_back("");
        return out;
    };
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#') continue;
        if (header.empty()) {
            header = split(line);
            continue;
        }
        const auto cells = split(line);
        std::map<std::string, std::string> row;
        for (size_t i = 0; i < header.size() && i < cells.size(); ++i) row[header[i]] = cells[i];
        rows.push_back(row);
    }
    return rows;
}

} // namespace

TEST_CASE("sweep: voxel size x encoding gives one row each, finer voxels smaller error, fp8 smaller files") {
    TempDir t;
    writeText(t / "ball.json", R"({"objects": [{"name": "ball", "source": {"sphere": {"radius": 1}}}],
        "image": {"width": 48, "height": 48}})");
    const auto r = runDmap("sweep " + t / "ball.json" + " -o " + t / "out" +
                           " --vary voxel-size=0.1,0.05 --vary encoding=float,fp8 --render --quiet");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    const auto rows = readCsv(t / "out/sweep.csv");
    REQUIRE(rows.size() == 4);
    std::map<std::pair<std::string, std::string>, std::map<std::string, std::string>> by;
    for (const auto& row : rows) {
        CHECK(row.at("status") == "0");
        by[{row.at("voxel-size"), row.at("encoding")}] = row;
        CHECK(std::stod(row.at("convert_seconds")) > 0);
        CHECK(std::stod(row.at("normal_error_mean_deg")) < 2.0);
        CHECK(std::stod(row.at("convert_peak_kb")) > 1000);
    }
    auto v = [&](const char* vs, const char* enc, const char* col) { return std::stod(by.at({vs, enc}).at(col)); };
    // Float storage of exact distances: errors are float rounding; fp8 quantises.
    CHECK(v("0.1", "float", "error_max_voxels") < 1e-5);
    CHECK(v("0.1", "fp8", "error_max_voxels") > v("0.1", "float", "error_max_voxels"));
    CHECK(v("0.05", "float", "active_voxels") > 3.5 * v("0.1", "float", "active_voxels"));
    CHECK(v("0.05", "fp8", "file_bytes") < v("0.05", "float", "file_bytes"));
    CHECK(v("0.05", "float", "normal_error_mean_deg") < v("0.1", "float", "normal_error_mean_deg"));
    CHECK(std::filesystem::exists(t / "out/error_mean_voxels_vs_convert_seconds.png"));
    CHECK(std::filesystem::exists(t / "out/normal_error_mean_deg_vs_render_seconds.png"));
}

TEST_CASE("sweep refuses unknown knobs and malformed --vary, writing nothing") {
    TempDir t;
    writeText(t / "ball.json", R"({"objects": [{"source": {"sphere": {"radius": 1}}}]})");
    for (const char* vary : {"colour=red", "voxel-size", "voxel-size=0.1,,0.2"}) {
        const auto r = runDmap("sweep " + t / "ball.json" + " -o " + t / "out --vary " + vary);
        CHECK_MESSAGE(r.status == 1, vary << ": " << r.output);
        CHECK(!std::filesystem::exists(t / "out"));
    }
}
