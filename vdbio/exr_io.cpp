#include "vdbio/exr_io.h"

#include "vdbio/atomic_file.h"

#include "core/base/errors.h"
#include "core/base/half.h"
#include "core/base/huge_pages.h"

#include <ImfChannelList.h>
#include <ImfFloatAttribute.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfIntAttribute.h>
#include <ImfMatrixAttribute.h>
#include <ImfOutputFile.h>
#include <ImfStringAttribute.h>
#include <ImfThreading.h>
#include <Imath/half.h>
#include <openexr.h>

#include <libdeflate.h>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <memory>
#include <numeric>
#include <thread>
#if defined(__x86_64__)
#include <immintrin.h>
#endif
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace dmap {
namespace {
/// zlib level for ZIPS, written through the OpenEXR library (ZIP goes through
/// libdeflate, kDeflateLevel): the fastest, for somewhat larger files than level 4.
constexpr int kZipLevel = 1;
/// Lines converted to half and handed to OpenEXR per call: 8 of its 16-line ZIP
/// blocks, enough for its threads, 2 MB of buffers for a 1920-wide RGBA image.
constexpr int kExrChunkLines = 128;

constexpr int kZipLines = kExrZipLines;
/// libdeflate level for ZIP chunks: faster than zlib's level 1, and smaller files
/// (docs/performance-log.md).
constexpr int kDeflateLevel = 2;

/// The EXR ZIP chunk of scanlines [y0, y0 + n): each line's channels in the
/// header's (name) order, half as 2 and float as 4 little-endian bytes; then, as
/// OpenEXR's Zip::compress does, bytes split into even and odd halves, a delta
/// predictor (+128), and a zlib stream (libdeflate). Stored raw when that is not
/// smaller, which readers recognise by the size.
void zipChunk(const ExrImage& im, const std::vector<size_t>& order, int y0, int n, libdeflate_compressor* comp,
              HugeVector<unsigned char>& raw, HugeVector<unsigned char>& tmp, HugeVector<unsigned char>& zbuf,
              std::vector<unsigned char>& out) {
    size_t lineBytes = 0;
    for (const auto& c : im.channels) lineBytes += size_t(im.width) * (c.half ? 2 : 4);
    const size_t len = lineBytes * size_t(n);
    raw.resize(len);
    unsigned char* p = raw.data();
    for (int y = y0; y < y0 + n; ++y)
        for (const size_t k : order) {
            const ExrChannel& c = im.channels[k];
            const size_t first = size_t(y) * size_t(im.width) * size_t(c.stride); // of the line, in values
            if (c.halfBits) { // (data is null for these)
                const uint16_t* h = c.halfBits + first;
                for (int x = 0; x < im.width; ++x, p += 2) std::memcpy(p, h + size_t(x) * size_t(c.stride), 2);
            } else if (c.half) {
                floatsToHalf(c.data + first, size_t(c.stride), reinterpret_cast<uint16_t*>(p), size_t(im.width)); // x86: little-endian
                p += 2 * size_t(im.width);
            } else {
                const float* src = c.data + first;
                for (int x = 0; x < im.width; ++x, p += 4) std::memcpy(p, src + size_t(x) * size_t(c.stride), 4);
            }
        }
    // Reorder into tmp (even bytes, then odd), then the predictor into raw.
    tmp.resize(len);
    const size_t halfLen = (len + 1) / 2, pairs = len / 2;
    unsigned char* even = tmp.data();
    unsigned char* odd = tmp.data() + halfLen;
    const unsigned char* r = raw.data();
    size_t j = 0;
#if defined(__SSE2__)
    const __m128i lowBytes = _mm_set1_epi16(0x00FF);
    for (; j + 16 <= pairs; j += 16) { // 32 bytes -> 16 even, 16 odd
        const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(r + 2 * j));
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(r + 2 * j + 16));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(even + j),
                         _mm_packus_epi16(_mm_and_si128(a, lowBytes), _mm_and_si128(b, lowBytes)));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(odd + j), _mm_packus_epi16(_mm_srli_epi16(a, 8), _mm_srli_epi16(b, 8)));
    }
#endif
    for (; j < pairs; ++j) {
        even[j] = r[2 * j];
        odd[j] = r[2 * j + 1];
    }
    if (len & 1) even[pairs] = r[len - 1];
    unsigned char* pred = raw.data(); // raw is no longer needed
    pred[0] = tmp[0];
    size_t i = 1;
#if defined(__SSE2__)
    const __m128i bias = _mm_set1_epi8(char(0x80));
    for (; i + 16 <= len; i += 16) {
        const __m128i cur = _mm_loadu_si128(reinterpret_cast<const __m128i*>(tmp.data() + i));
        const __m128i prev = _mm_loadu_si128(reinterpret_cast<const __m128i*>(tmp.data() + i - 1));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(pred + i), _mm_add_epi8(_mm_sub_epi8(cur, prev), bias));
    }
#endif
    for (; i < len; ++i) pred[i] = (unsigned char)(tmp[i] - tmp[i - 1] + 128);
    std::swap(raw, tmp); // tmp: the predicted bytes; raw: the reordered (kept for the fallback below)
    // Deflated into the thread's scratch, then copied at its size: an output sized to
    // the bound (and zeroed by resize) would touch many times the memory it keeps,
    // fresh pages of the worker's arena, each a page fault.
    if (zbuf.size() < libdeflate_zlib_compress_bound(comp, len)) zbuf.resize(libdeflate_zlib_compress_bound(comp, len));
    const size_t z = libdeflate_zlib_compress(comp, tmp.data(), len, zbuf.data(), zbuf.size());
    if (z == 0 || z >= len) { // stored: the scanlines as they are, undo the reorder
        out.resize(len);
        for (size_t j = 0; j < pairs; ++j) {
            out[2 * j] = raw[j];
            out[2 * j + 1] = raw[halfLen + j];
        }
        if (len & 1) out[len - 1] = raw[pairs];
    } else {
        out.assign(zbuf.begin(), zbuf.begin() + std::ptrdiff_t(z));
    }
}

void check(exr_result_t r, const char* what) {
    if (r != EXR_ERR_SUCCESS) throw std::runtime_error(std::string(what) + ": " + exr_get_default_error_message(r));
}

/// Per thread: one compressor, reused buffers.
struct ZipScratch {
    std::unique_ptr<libdeflate_compressor, void (*)(libdeflate_compressor*)> comp{
        libdeflate_alloc_compressor(kDeflateLevel), libdeflate_free_compressor};
    HugeVector<unsigned char> raw, tmp, z; // a band's bytes: reused by every chunk the thread compresses
};

/// Chunk data lists channels in the file's order: sorted by name.
std::vector<size_t> fileOrder(const ExrImage& im) {
    std::vector<size_t> order(im.channels.size());
    std::iota(order.begin(), order.end(), size_t(0));
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return im.channels[a].name < im.channels[b].name; });
    return order;
}

/// ZIP files through OpenEXRCore: the header, then the compressed chunks in order.
void writeZipCore(const std::string& file, const ExrImage& im, const std::vector<std::vector<unsigned char>>& packed) {
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char*) {}; // errors come back as codes
    exr_context_t ctx = nullptr;
    check(exr_start_write(&ctx, file.c_str(), EXR_WRITE_FILE_DIRECTLY, &init), "start");
    std::unique_ptr<exr_context_t, void (*)(exr_context_t*)> guard(&ctx, [](exr_context_t* c) { exr_finish(c); });
    int part = 0;
    check(exr_add_part(ctx, nullptr, EXR_STORAGE_SCANLINE, &part), "part"); // single part: no name
    check(exr_initialize_required_attr_simple(ctx, part, im.width, im.height, EXR_COMPRESSION_ZIP), "header");
    for (const auto& c : im.channels)
        if (exr_add_channel(ctx, part, c.name.c_str(), c.half ? EXR_PIXEL_HALF : EXR_PIXEL_FLOAT,
                            EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1) != EXR_ERR_SUCCESS)
            throw std::runtime_error("channel \"" + c.name + "\"");
    for (const auto& [k, v] : im.strings) check(exr_attr_set_string(ctx, part, k.c_str(), v.c_str()), k.c_str());
    for (const auto& [k, v] : im.floats) check(exr_attr_set_float(ctx, part, k.c_str(), v), k.c_str());
    for (const auto& [k, v] : im.ints) check(exr_attr_set_int(ctx, part, k.c_str(), v), k.c_str());
    for (const auto& [k, v] : im.matrices) {
        exr_attr_m44f_t m;
        std::copy(v.begin(), v.end(), m.m);
        check(exr_attr_set_m44f(ctx, part, k.c_str(), &m), k.c_str());
    }
    check(exr_write_header(ctx), "write header");
    for (size_t i = 0; i < packed.size(); ++i)
        check(exr_write_scanline_chunk(ctx, part, int(i) * kZipLines, packed[i].data(), packed[i].size()), "write chunk");
    guard.release();
    check(exr_finish(&ctx), "finish");
}

} // namespace

struct ExrZipChunks::Impl {
    int width, height;
    std::vector<std::vector<unsigned char>> packed;
    std::unique_ptr<std::atomic<bool>[]> done;
    tbb::enumerable_thread_specific<ZipScratch> scratch;
};

ExrZipChunks::ExrZipChunks(int width, int height) : impl_(new Impl) {
    impl_->width = width;
    impl_->height = height;
    const int chunks = height > 0 ? (height + kZipLines - 1) / kZipLines : 0;
    impl_->packed.resize(size_t(chunks));
    impl_->done.reset(new std::atomic<bool>[size_t(chunks)]);
    for (int i = 0; i < chunks; ++i) impl_->done[size_t(i)] = false;
}
ExrZipChunks::~ExrZipChunks() = default;
int ExrZipChunks::width() const { return impl_->width; }
int ExrZipChunks::height() const { return impl_->height; }

void ExrZipChunks::add(int index, const ExrImage& lines, int firstLine) {
    const int chunks = int(impl_->packed.size());
    const int y0 = index * kZipLines - firstLine, n = std::min(kZipLines, impl_->height - index * kZipLines);
    if (index < 0 || index >= chunks || lines.width != impl_->width || y0 < 0 || y0 + n > lines.height)
        throw std::logic_error("ExrZipChunks::add: chunk " + std::to_string(index) + " is not in the " +
                               std::to_string(lines.width) + "x" + std::to_string(lines.height) + " lines from line " +
                               std::to_string(firstLine));
    ZipScratch& sc = impl_->scratch.local();
    if (!sc.comp) throw std::bad_alloc();
    zipChunk(lines, fileOrder(lines), y0, n, sc.comp.get(), sc.raw, sc.tmp, sc.z, impl_->packed[size_t(index)]);
    impl_->done[size_t(index)] = true;
}

bool ExrZipChunks::complete() const {
    for (size_t i = 0; i < impl_->packed.size(); ++i)
        if (!impl_->done[i]) return false;
    return true;
}

void writeExr(const std::filesystem::path& path, const ExrImage& im, int threads, const ExrZipChunks* chunks) {
    if (im.width < 1 || im.height < 1) throw UserError(path.string() + ": cannot write an empty image");
    if (chunks && (im.compression != ExrCompression::Zip || chunks->width() != im.width || chunks->height() != im.height ||
                   !chunks->complete()))
        throw std::logic_error("writeExr: the compressed chunks do not match the image");
    AtomicFile file(path);
    try {
        if (threads <= 0) threads = int(std::max(1u, std::thread::hardware_concurrency()));
        if (im.compression == ExrCompression::Zip) {
            std::unique_ptr<ExrZipChunks> own; // the whole image's chunks, compressed here (in parallel)
            if (!chunks) {
                own = std::make_unique<ExrZipChunks>(im.width, im.height);
                const int n = (im.height + kZipLines - 1) / kZipLines;
                auto compress = [&](int first, int last) {
                    for (int i = first; i < last; ++i) own->add(i, im, 0);
                };
                if (threads > 1)
                    tbb::parallel_for(tbb::blocked_range<int>(0, n, 2), [&](const tbb::blocked_range<int>& r) { compress(r.begin(), r.end()); });
                else
                    compress(0, n);
                chunks = own.get();
            }
            writeZipCore(file.tempPath().string(), im, chunks->impl()->packed);
            file.commit();
            return;
        }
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
        for (const auto& [k, v] : im.matrices) {
            Imath::M44f m;
            std::copy(v.begin(), v.end(), &m[0][0]);
            header.insert(k, Imf::M44fAttribute(m));
        }
        for (const auto& c : im.channels) header.channels().insert(c.name, Imf::Channel(c.half ? Imf::HALF : Imf::FLOAT));
        // Float channels are written in place through their stride. Half channels are
        // converted kExrChunkLines lines at a time into one small buffer per channel
        // (the frame buffer's base moved so those lines land in it), not into a half
        // copy of the whole image: less fresh memory, and OpenEXR still compresses
        // each chunk's line blocks in its threads.
        const int chunk = std::min(im.height, kExrChunkLines);
        std::vector<std::vector<Imath::half>> halves;
        for (const auto& c : im.channels)
            if (c.half && !c.halfBits) halves.emplace_back(size_t(chunk) * size_t(im.width));
        const size_t rowHalf = sizeof(Imath::half) * size_t(im.width);
        Imf::OutputFile out(file.tempPath().c_str(), header);
        for (int y0 = 0; y0 < im.height; y0 += chunk) {
            const int lines = std::min(chunk, im.height - y0);
            Imf::FrameBuffer fb;
            size_t hi = 0;
            for (const auto& c : im.channels) {
                if (c.halfBits) {
                    fb.insert(c.name, Imf::Slice(Imf::HALF, reinterpret_cast<char*>(const_cast<uint16_t*>(c.halfBits)),
                                                 sizeof(uint16_t) * c.stride, sizeof(uint16_t) * c.stride * im.width));
                    continue;
                }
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
            else if (auto* m = dynamic_cast<const Imf::M44fAttribute*>(&it.attribute()))
                std::copy(&m->value()[0][0], &m->value()[0][0] + 16, r.matrices[it.name()].begin());
        }
    } catch (const std::exception& e) {
        throw UserError(path.string() + ": cannot read EXR: " + e.what());
    }
    return r;
}

} // namespace dmap
