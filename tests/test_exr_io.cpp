// EXR writer: half channels converted in line chunks, float channels in place;
// every value must come back (half-rounded or exact) for heights that are not a
// multiple of the chunk, interleaved and planar channels, one and several threads.
#include "vdbio/exr_io.h"

#include <Imath/half.h>
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <cstring>
#include <vector>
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

TEST_CASE("EXR: floatsToHalf rounds exactly as Imath::half, strided, every float class") {
    // Every float whose top 19 bits vary (sign, exponent, the mantissa bits that
    // decide half rounding, and both halves of the tie), plus specials.
    std::vector<float> v;
    for (uint32_t hi = 0; hi < (1u << 19); ++hi)
        for (const uint32_t lo : {0u, 0xFFFu, 0x1000u, 0x1001u, 0x1FFFu}) {
            const uint32_t bits = (hi << 13) | lo;
            float f;
            std::memcpy(&f, &bits, sizeof f);
            if (!std::isnan(f)) v.push_back(f); // NaN payloads are not compared
        }
    for (const float f : {0.0f, -0.0f, 65504.0f, 65520.0f, -65520.0f, 5.96e-8f, 2.98e-8f, 1e-10f, INFINITY, -INFINITY})
        v.push_back(f);
    for (const size_t stride : {size_t(1), size_t(3), size_t(4)}) {
        CAPTURE(stride);
        const size_t n = v.size() / stride;
        std::vector<uint16_t> got(n);
        dmap::floatsToHalf(v.data(), stride, got.data(), n);
        size_t bad = 0;
        for (size_t i = 0; i < n; ++i) bad += got[i] != Imath::half(v[i * stride]).bits();
        CHECK(bad == 0);
    }
    // Lengths that are not a multiple of 4: the tail.
    std::vector<uint16_t> seven(7);
    const float in[7] = {1.0f, -2.5f, 1e-5f, 70000.0f, 0.333333f, -0.0f, 3.14159f};
    dmap::floatsToHalf(in, 1, seven.data(), 7);
    for (int i = 0; i < 7; ++i) CHECK(seven[size_t(i)] == Imath::half(in[i]).bits());
}

TEST_CASE("EXR: ZIP chunks that do not compress are stored, attributes and every compression read back") {
    // Random bits do not deflate: the writer stores such chunks as they are, which
    // readers recognise by the size. Header attributes survive; the OpenEXR-library
    // compressions (None, RLE, ZIPS) give the same pixels as the default ZIP writer.
    const auto dir = std::filesystem::temp_directory_path() / ("dmap_exr_noise_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    const int w = 53, h = 41;
    const size_t n = size_t(w) * h;
    std::vector<float> noise(3 * n);
    uint64_t state = 12345;
    for (auto& f : noise) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        uint32_t bits = uint32_t(state >> 32);
        bits = (bits & 0x8FFFFFFFu) | 0x30000000u; // finite, of varied exponent
        std::memcpy(&f, &bits, sizeof f);
    }
    for (const auto comp : {dmap::ExrCompression::Zip, dmap::ExrCompression::None, dmap::ExrCompression::Rle,
                            dmap::ExrCompression::Zips}) {
        CAPTURE(int(comp));
        dmap::ExrImage im;
        im.width = w;
        im.height = h;
        im.compression = comp;
        im.channels.push_back({"Y", noise.data(), 3, true});
        im.channels.push_back({"Z", noise.data() + 1, 3, false});
        im.channels.push_back({"A", noise.data() + 2, 3, true});
        im.strings["dmapVersion"] = "test";
        im.floats["renderTime"] = 1.25f;
        im.ints["samples"] = 7;
        const auto path = dir / "n.exr";
        dmap::writeExr(path, im, 2);
        const auto back = dmap::readExr(path);
        REQUIRE(back.width == w);
        REQUIRE(back.height == h);
        CHECK(back.strings.at("dmapVersion") == "test");
        CHECK(back.floats.at("renderTime") == 1.25f);
        CHECK(back.ints.at("samples") == 7);
        size_t bad = 0;
        for (size_t i = 0; i < n; ++i) {
            bad += back.channels.at("Y")[i] != float(Imath::half(noise[3 * i]));
            bad += back.channels.at("Z")[i] != noise[3 * i + 1];
            bad += back.channels.at("A")[i] != float(Imath::half(noise[3 * i + 2]));
        }
        CHECK(bad == 0);
        if (comp == dmap::ExrCompression::Zip) CHECK(std::filesystem::file_size(path) > 7 * n); // stored, not deflated
    }
    std::filesystem::remove_all(dir);
}

TEST_CASE("EXR: chunks compressed band by band give the whole-image writer's file, byte for byte") {
    // ExrZipChunks: the renderer hands over 16-line bands of half RGBA as they are
    // done, in any order; the file must be the one writeExr makes from the whole
    // image (same header, same chunks). Heights with and without a short last chunk.
    const auto dir = std::filesystem::temp_directory_path() / ("dmap_exr_bands_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    for (const int h : {1, 16, 17, 100}) {
        CAPTURE(h);
        const int w = 53;
        std::vector<uint16_t> bits(size_t(w) * h * 4);
        for (size_t i = 0; i < bits.size(); ++i) bits[i] = Imath::half(float(std::sin(0.01 * double(i)) * 2.0)).bits();
        const char* names[4] = {"R", "G", "B", "A"};
        dmap::ExrImage whole;
        whole.width = w;
        whole.height = h;
        whole.strings["software"] = "test";
        whole.floats["renderTime"] = 1.5f;
        for (int c = 0; c < 4; ++c) whole.channels.push_back({names[c], nullptr, 4, true, bits.data() + c});
        dmap::ExrZipChunks chunks(w, h);
        const int n = (h + dmap::kExrZipLines - 1) / dmap::kExrZipLines;
        for (int k = n - 1; k >= 0; --k) { // last band first
            CHECK_FALSE(chunks.complete());
            const int y0 = k * dmap::kExrZipLines;
            dmap::ExrImage band;
            band.width = w;
            band.height = std::min(dmap::kExrZipLines, h - y0);
            for (int c = 0; c < 4; ++c) band.channels.push_back({names[c], nullptr, 4, true, bits.data() + size_t(y0) * w * 4 + c});
            chunks.add(k, band, y0);
        }
        CHECK(chunks.complete());
        dmap::ExrImage header = whole; // the pixels come from the chunks
        for (auto& c : header.channels) c.halfBits = nullptr;
        dmap::writeExr(dir / "whole.exr", whole, 2);
        dmap::writeExr(dir / "bands.exr", header, 2, &chunks);
        auto bytes = [](const std::filesystem::path& p) {
            std::ifstream in(p, std::ios::binary);
            return std::vector<char>(std::istreambuf_iterator<char>(in), {});
        };
        const auto a = bytes(dir / "whole.exr"), b = bytes(dir / "bands.exr");
        CHECK(a.size() > 100);
        CHECK(a == b);
        // A band of the wrong size, and chunks that do not match the image, are refused.
        dmap::ExrImage wrong;
        wrong.width = w + 1;
        wrong.height = 1;
        CHECK_THROWS(chunks.add(0, wrong, 0));
        dmap::ExrImage shortBand = whole; // fewer lines than the chunk needs
        shortBand.height = std::min(h, dmap::kExrZipLines) - 1;
        CHECK_THROWS(chunks.add(0, shortBand, 0));
        dmap::ExrImage other = header;
        other.height = h + 16;
        CHECK_THROWS(dmap::writeExr(dir / "other.exr", other, 2, &chunks));
        CHECK_FALSE(std::filesystem::exists(dir / "other.exr"));
    }
    std::filesystem::remove_all(dir);
}
