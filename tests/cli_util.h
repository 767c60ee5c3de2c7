// cli_util.h: helpers for tests that run the dmap program (DMAP_EXE).
#pragma once

#include <nlohmann/json.hpp>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace dmap::test {

struct RunResult {
    int status = -1;    ///< exit status
    std::string output; ///< stdout and stderr together
};

/// Runs `PROGRAM ARGS` through the shell (ARGS is shell syntax) and captures its output.
inline RunResult runProgram(const std::string& program, const std::string& args) {
    RunResult r;
    const std::string cmd = program + " " + args + " 2>&1";
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return r;
    std::array<char, 4096> buf;
    size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
    const int st = pclose(p);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return r;
}

/// Runs `dmap ARGS` (DMAP_EXE).
inline RunResult runDmap(const std::string& args) { return runProgram(DMAP_EXE, args); }

/// A fresh scratch folder per call, removed at scope exit.
struct TempDir {
    std::filesystem::path path;
    TempDir() {
        static int counter = 0;
        path = std::filesystem::temp_directory_path() /
               ("dmap_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
        std::filesystem::create_directories(path);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    std::string operator/(const std::string& name) const { return (path / name).string(); }
};

inline void writeText(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::binary) << text;
}

inline std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

inline nlohmann::json readJson(const std::string& path) { return nlohmann::json::parse(readText(path)); }

/// Files in a folder (to check that a failed run left nothing behind).
inline size_t fileCount(const std::filesystem::path& dir) {
    size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) n += e.is_regular_file();
    return n;
}

} // namespace dmap::test
