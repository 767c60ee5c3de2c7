// fuzz_util.h: what every reader's libFuzzer target shares. A target hands the
// input to dmap's real reader entry point (the one the CLI calls); a UserError is
// the normal answer to a bad file, anything else (another exception, a sanitizer
// report, a timeout, an allocation past libFuzzer's limit) is a finding.
#pragma once

#include "core/base/errors.h"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

namespace dmap::fuzz {

/// A folder of this process for the inputs of readers that take a path.
inline const std::filesystem::path& scratch() {
    static const std::filesystem::path dir = [] {
        const char* base = std::getenv("DMAP_FUZZ_TMP");
        std::filesystem::path d = std::filesystem::path(base ? base : "/tmp") / ("dmap_fuzz_" + std::to_string(::getpid()));
        std::filesystem::create_directories(d);
        // The memory budget refuses before libFuzzer's 2 GiB malloc limit would.
        ::setenv("DMAP_MEMORY_LIMIT_MB", "1024", 1);
        return d;
    }();
    return dir;
}

/// Writes bytes to scratch()/name and returns the path.
inline std::filesystem::path writeInput(const std::string& name, const uint8_t* data, size_t size) {
    const auto p = scratch() / name;
    std::ofstream(p, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), std::streamsize(size));
    return p;
}

/// Runs f; UserError is a normal outcome.
template <class F> int run(F&& f) {
    try {
        f();
    } catch (const UserError&) {
    }
    return 0;
}

} // namespace dmap::fuzz
