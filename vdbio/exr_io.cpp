#include "exr_io.h"

#include "atomic_file.h"

#include "core/errors.h"

#include <ImfChannelList.h>
#include <ImfFloatAttribute.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfIntAttribute.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>
#include <ImfThreading.h>
#include <Imath/half.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cstring>
#include <thread>
#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace dmap {
namespace {
/// zlib level for ZIP/ZIPS: 1 writes a 1920x1080 half RGBA render in about 0.8x
/// the time of OpenEXR's default 4 for a 1.4x larger file (1.19 vs 0.83 MB).
constexpr int kZipLevel = 1;
/// Lines converted to half and handed to OpenEXR per call: 8 of its 16-line ZIP
/// blocks, enough for its threads, 2 MB of buffers for a 1920-wide RGBA image.
constexpr int kExrChunkLines = 128;
#if defined(__x86_64__)
__attribute__((target("f16c"))) void floatsToHalfF16c(const float* s, size_t stride, uint16_t* d, size_t n) {
    size_t i = 0;
    for (; i + 4 <= n; i += 4, s += 4 * stride) {
        const __m128 v = _mm_set_ps(s[3 * stride], s[2 * stride], s[stride], s[0]);
        _mm_storel_epi64(reinterpret_cast<__m128i*>(d + i), _mm_cvtps_ph(v, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC));
    }
    for (; i < n; ++i, s += stride) d[i] = _cvtss_sh(*s, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
}
#endif

} // namespace

void floatsToHalf(const float* src, size_t stride, uint16_t* dst, size_t n) {
#if defined(__x86_64__)
    static const bool f16c = __builtin_cpu_supports("f16c");
    if (f16c) {
        floatsToHalfF16c(src, stride, dst, n);
        return;
    }
#endif
    for (size_t i = 0; i < n; ++i) dst[i] = Imath::half(src[i * stride]).bits();
}

void writeExr(const std::filesystem::path& path, const ExrImage& im, int threads) {
    if (im.width < 1 || im.height < 1) throw UserError(path.string() + ": cannot write an empty image");
    AtomicFile file(path);
    try {
        if (threads <= 0) threads = int(std::max(1u, std::thread::hardware_concurrency()));
        if (Imf::globalThreadCount() != threads) Imf::setGlobalThreadCount(threads);
        Imf::Compression comp = Imf::ZIP_COMPRESSION;
        switch (im.compression) {
        case ExrCompression::None: comp = Imf::NO_COMPRESSION; break;
        case ExrCompression::Rle: comp = Imf::RLE_COMPRESSION; break;
        case ExrCompression::Zips: comp = Imf::ZIPS_COMPRESSION; break;
        case ExrCompression::Zip: comp = Imf::ZIP_COMPRESSION; break;
        }
        Imf::Header header(im.width, im.height, 1.0f, Imath::V2f(0, 0), 1.0f, Imf::INCREASING_Y, comp);
        header.zipCompressionLevel() = kZipLevel;
        for (const auto& [k, v] : im.strings) header.insert(k, Imf::StringAttribute(v));
        for (const auto& [k, v] : im.floats) header.insert(k, Imf::FloatAttribute(v));
        for (const auto& [k, v] : im.ints) header.insert(k, Imf::IntAttribute(v));
        for (const auto& c : im.channels) header.channels().insert(c.name, Imf::Channel(c.half ? Imf::HALF : Imf::FLOAT));
        // Float channels are written in place through their stride. Half channels are
        // converted kExrChunkLines lines at a time into one small buffer per channel
        // (the frame buffer's base moved so those lines land in it), not into a half
        // copy of the whole image: less fresh memory, and OpenEXR still compresses
        // each chunk's line blocks in its threads.
        const int chunk = std::min(im.height, kExrChunkLines);
        std::vector<std::vector<Imath::half>> halves;
        for (const auto& c : im.channels)
            if (c.half) halves.emplace_back(size_t(chunk) * size_t(im.width));
        const size_t rowHalf = sizeof(Imath::half) * size_t(im.width);
        Imf::OutputFile out(file.tempPath().c_str(), header);
        for (int y0 = 0; y0 < im.height; y0 += chunk) {
            const int lines = std::min(chunk, im.height - y0);
            Imf::FrameBuffer fb;
            size_t hi = 0;
            for (const auto& c : im.channels) {
                if (!c.half) {
                    fb.insert(c.name, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(c.data)),
                                                 sizeof(float) * c.stride, sizeof(float) * c.stride * im.width));
                    continue;
                }
                auto& h = halves[hi++];
                const size_t first = size_t(y0) * size_t(im.width), count = size_t(lines) * size_t(im.width);
                static_assert(sizeof(Imath::half) == sizeof(uint16_t), "half is 16 bits");
                auto convert = [&](size_t a, size_t b) {
                    floatsToHalf(c.data + (first + a) * c.stride, size_t(c.stride), reinterpret_cast<uint16_t*>(h.data() + a), b - a);
                };
                if (threads > 1)
                    tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 1 << 15),
                                      [&](const tbb::blocked_range<size_t>& r) { convert(r.begin(), r.end()); });
                else
                    convert(0, count);
                // Line y of the image is at base + y * rowHalf: base points y0 lines before the buffer.
                char* base = reinterpret_cast<char*>(h.data()) - ptrdiff_t(y0) * ptrdiff_t(rowHalf);
                fb.insert(c.name, Imf::Slice(Imf::HALF, base, sizeof(Imath::half), rowHalf));
            }
            out.setFrameBuffer(fb);
            out.writePixels(lines);
        }
    } catch (const UserError&) {
        throw;
    } catch (const std::exception& e) {
        throw UserError(path.string() + ": cannot write EXR: " + e.what());
    }
    file.commit();
}

ExrContents readExr(const std::filesystem::path& path) {
    ExrContents r;
    try {
        Imf::InputFile in(path.c_str());
        const Imf::Header& h = in.header();
        const Imath::Box2i dw = h.dataWindow();
        r.width = dw.max.x - dw.min.x + 1;
        r.height = dw.max.y - dw.min.y + 1;
        const size_t n = size_t(r.width) * r.height;
        Imf::FrameBuffer fb;
        for (auto it = h.channels().begin(); it != h.channels().end(); ++it) {
            auto& v = r.channels[it.name()];
            v.assign(n, 0.0f);
            r.channelIsHalf[it.name()] = it.channel().type == Imf::HALF;
            char* base = reinterpret_cast<char*>(v.data()) - (size_t(dw.min.x) + size_t(dw.min.y) * r.width) * sizeof(float);
            fb.insert(it.name(), Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * r.width));
        }
        in.setFrameBuffer(fb);
        in.readPixels(dw.min.y, dw.max.y);
        for (auto it = h.begin(); it != h.end(); ++it) {
            if (auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute())) r.strings[it.name()] = s->value();
            else if (auto* f = dynamic_cast<const Imf::FloatAttribute*>(&it.attribute())) r.floats[it.name()] = f->value();
            else if (auto* i = dynamic_cast<const Imf::IntAttribute*>(&it.attribute())) r.ints[it.name()] = i->value();
        }
    } catch (const std::exception& e) {
        throw UserError(path.string() + ": cannot read EXR: " + e.what());
    }
    return r;
}

} // namespace dmap
