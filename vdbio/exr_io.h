// exr_io.h: OpenEXR images (scanline, one part) written atomically, and read back.
//
// Channels are float arrays, row-major, row 0 at the top; each is stored as half
// or 32-bit float. Header attributes carry string, float and int metadata (render
// time, samples, camera, dmap version). Compression: ZIP over 16 scanlines by
// default, each chunk compressed by libdeflate on `threads` TBB workers and
// written through OpenEXRCore's chunk API (the OpenEXR library's own ZIP goes
// through zlib: slower, and larger files; docs/performance-log.md). None, RLE and
// ZIPS go through the OpenEXR library.
#pragma once

#include "core/base/half.h"

#include <cstddef>
#include <cstdint>
#include <array>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace dmap {

struct ExrChannel {
    std::string name;       ///< e.g. "R", "Z", "N.X"
    const float* data = nullptr; ///< width * height values, `stride` floats apart
    int stride = 1;
    bool half = true;
    /// Instead of data: half bits already converted (half channels only), `stride`
    /// values apart.
    const uint16_t* halfBits = nullptr;
};

enum class ExrCompression { None, Rle, Zips, Zip };

struct ExrImage {
    int width = 0, height = 0;
    std::vector<ExrChannel> channels;
    std::map<std::string, std::string> strings;
    std::map<std::string, float> floats;
    std::map<std::string, int> ints;
    /// 4x4 float matrices (Imath's M44f layout: row-major, row vectors), e.g. the
    /// standard worldToCamera and worldToNDC attributes.
    std::map<std::string, std::array<float, 16>> matrices;
    ExrCompression compression = ExrCompression::Zip;
};

/// Lines per ZIP chunk (the EXR format's).
constexpr int kExrZipLines = 16;

/// ZIP chunks compressed while an image is still being produced (a renderer's
/// band of lines at a time), so no whole-image buffer is needed; writeExr then
/// writes them. Thread-safe for distinct chunks.
class ExrZipChunks {
public:
    ExrZipChunks(int width, int height);
    ~ExrZipChunks();
    ExrZipChunks(const ExrZipChunks&) = delete;
    ExrZipChunks& operator=(const ExrZipChunks&) = delete;
    /// Compresses chunk `index` (lines 16 index .. ) from `lines`: the image's lines
    /// from firstLine on (the image's width, the channels the file will have; data
    /// or halfBits), holding at least that chunk's lines: a band of a render
    /// (firstLine its first line) or the whole image (0).
    void add(int index, const ExrImage& lines, int firstLine);
    int width() const;
    int height() const;
    bool complete() const; ///< every chunk added
    struct Impl;
    const Impl* impl() const { return impl_.get(); }

private:
    std::unique_ptr<Impl> impl_;
};

/// Writes atomically (UserError naming the path on failure; no partial file).
/// chunks: the image's pixels already compressed (then the image gives the size,
/// channel names and types and the attributes, not the data; ZIP only).
void writeExr(const std::filesystem::path& path, const ExrImage& image, int threads = 0,
              const ExrZipChunks* chunks = nullptr);

struct ExrContents {
    int width = 0, height = 0;
    std::map<std::string, std::vector<float>> channels; ///< every channel as float
    std::map<std::string, bool> channelIsHalf;
    std::map<std::string, std::string> strings;
    std::map<std::string, float> floats;
    std::map<std::string, int> ints;
    std::map<std::string, std::array<float, 16>> matrices;
};

/// Reads every channel and the string/float/int/M44f attributes (UserError on failure).
ExrContents readExr(const std::filesystem::path& path);

} // namespace dmap
