// EXR writer: half channels converted in line chunks, float channels in place;
// every value must come back (half-rounded or exact) for heights that are not a
// multiple of the chunk, interleaved and planar channels, one and several threads.
#include "vdbio/exr_io.h"

#include <Imath/half.h>
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <unistd.h>

TEST_CASE("EXR: half and float channels round-trip through the chunked writer") {
    const auto dir = std::filesystem::temp_directory_path() / ("dmap_exr_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    for (const int h : {1, 127, 128, 129, 300}) {
        for (const int threads : {1, 2}) {
            CAPTURE(h);
            CAPTURE(threads);
            const int w = 37;
            const size_t n = size_t(w) * h;
            std::vector<float> rgba(4 * n), depth(n);
            for (size_t i = 0; i < n; ++i) {
                for (int c = 0; c < 4; ++c) rgba[4 * i + c] = float(std::sin(0.001 * double(i) + c) * 3.0);
                depth[i] = float(1e3 + 0.123 * double(i));
            }
            dmap::ExrImage im;
            im.width = w;
            im.height = h;
            const char* names[4] = {"R", "G", "B", "A"};
            for (int c = 0; c < 4; ++c) im.channels.push_back({names[c], rgba.data() + c, 4, true});
            im.channels.push_back({"Z", depth.data(), 1, false});
            const auto path = dir / "t.exr";
            dmap::writeExr(path, im, threads);
            const auto back = dmap::readExr(path);
            REQUIRE(back.width == w);
            REQUIRE(back.height == h);
            for (int c = 0; c < 4; ++c) {
                const auto& v = back.channels.at(names[c]);
                REQUIRE(v.size() == n);
                CHECK(back.channelIsHalf.at(names[c]));
                size_t bad = 0;
                for (size_t i = 0; i < n; ++i) bad += v[i] != float(Imath::half(rgba[4 * i + c]));
                CHECK(bad == 0);
            }
            const auto& z = back.channels.at("Z");
            size_t bad = 0;
            for (size_t i = 0; i < n; ++i) bad += z[i] != depth[i];
            CHECK(bad == 0);
        }
    }
    std::filesystem::remove_all(dir);
}
