#include "vdbio/png_io.h"

#include "vdbio/atomic_file.h"

#include "core/base/errors.h"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

namespace dmap {
namespace {

uint8_t encodeSrgb(double v) {
    v = std::max(0.0, std::min(1.0, v));
    const double s = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
    return uint8_t(std::lround(s * 255.0));
}

struct FileCloser {
    void operator()(FILE* f) const { if (f) std::fclose(f); }
};

} // namespace

std::vector<uint8_t> toSrgb8(const float* rgba, int width, int height) {
    const size_t n = size_t(width) * height;
    std::vector<uint8_t> out(n * 4);
    for (size_t i = 0; i < n; ++i) {
        const double a = rgba[4 * i + 3];
        const double inv = a > 0.0 ? 1.0 / a : 0.0;
        for (int c = 0; c < 3; ++c) out[4 * i + c] = encodeSrgb(rgba[4 * i + c] * inv);
        out[4 * i + 3] = uint8_t(std::lround(std::max(0.0, std::min(1.0, a)) * 255.0));
    }
    return out;
}

void writePng(const std::filesystem::path& path, const uint8_t* rgba8, int width, int height) {
    AtomicFile file(path);
    {
        std::unique_ptr<FILE, FileCloser> fp(std::fopen(file.tempPath().c_str(), "wb"));
        if (!fp) throw UserError(path.string() + ": cannot open for writing");
        png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
        png_infop info = png ? png_create_info_struct(png) : nullptr;
        if (!png || !info) {
            png_destroy_write_struct(&png, &info);
            throw UserError(path.string() + ": cannot initialise libpng");
        }
        if (setjmp(png_jmpbuf(png))) {
            png_destroy_write_struct(&png, &info);
            throw UserError(path.string() + ": libpng failed while writing");
        }
        png_init_io(png, fp.get());
        png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE,
                     PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
        png_set_sRGB(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
        png_write_info(png, info);
        for (int y = 0; y < height; ++y)
            png_write_row(png, const_cast<png_bytep>(rgba8 + size_t(y) * width * 4));
        png_write_end(png, nullptr);
        png_destroy_write_struct(&png, &info);
        if (std::fflush(fp.get()) != 0) throw UserError(path.string() + ": write failed");
    }
    file.commit();
}

std::vector<uint8_t> readPng(const std::filesystem::path& path, int& width, int& height) {
    png_image img{};
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&img, path.c_str())) throw UserError(path.string() + ": cannot read PNG");
    img.format = PNG_FORMAT_RGBA;
    std::vector<uint8_t> buf(PNG_IMAGE_SIZE(img));
    if (!png_image_finish_read(&img, nullptr, buf.data(), 0, nullptr)) {
        png_image_free(&img);
        throw UserError(path.string() + ": cannot decode PNG");
    }
    width = int(img.width);
    height = int(img.height);
    return buf;
}

} // namespace dmap
