// png_io.h: 8-bit sRGB PNG previews (libpng), written atomically.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

namespace dmap {

/// Linear premultiplied RGBA floats -> 8-bit sRGB RGBA (colour un-premultiplied,
/// clamped to [0, 1], sRGB transfer curve; alpha linear).
std::vector<uint8_t> toSrgb8(const float* rgba, int width, int height);

/// Writes width x height RGBA8 pixels atomically (UserError naming the path on failure).
void writePng(const std::filesystem::path& path, const uint8_t* rgba8, int width, int height);

/// Reads a PNG as RGBA8 (for tests); UserError on failure.
std::vector<uint8_t> readPng(const std::filesystem::path& path, int& width, int& height);

} // namespace dmap
