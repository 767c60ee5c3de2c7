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
#include <vector>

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

/// Whether a folder holds an output's temporary (AtomicFile's ".NAME.tmp.PID.N").
inline bool hasTemporaries(const std::filesystem::path& dir) {
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.path().filename().string().find(".tmp.") != std::string::npos) return true;
    return false;
}

/// Starts the dmap program with `args` as a child (stdout and stderr to /dev/null);
/// its pid, for signals and concurrent runs.
inline pid_t spawnDmap(const std::vector<std::string>& args) {
    const pid_t pid = ::fork();
    if (pid == 0) {
        std::vector<char*> argv{const_cast<char*>(DMAP_EXE)};
        for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        if (!std::freopen("/dev/null", "w", stdout) || !std::freopen("/dev/null", "w", stderr)) ::_exit(127);
        ::execv(DMAP_EXE, argv.data());
        ::_exit(127);
    }
    return pid;
}

/// Files in a folder (to check that a failed run left nothing behind).
inline size_t fileCount(const std::filesystem::path& dir) {
    size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) n += e.is_regular_file();
    return n;
}

} // namespace dmap::test
