// encoding.h: how distances are stored, and the error each storage can add.
//
// float : 32-bit float, rounding error <= 2^-24 * |d| (<= 2^-24 * halfWidth voxels).
// half  : .vdb with half-float storage; values |d| <= background, so the error is
//         <= 2^-11 * |d| <= 2^-11 * halfWidth voxels (round to nearest, 11-bit
//         mantissa), plus 2^-25 world units where |d| < 2^-14 (half subnormals),
//         which matters only for voxels smaller than about 1e-3 world units. Half
//         cannot hold a background of 65504 world units or more.
// fp16  : NanoVDB Fp16, per-leaf code * quantum + minimum with quantum =
//         (leaf max - leaf min) / 65535; error <= quantum / 2 <= halfWidth / 65535 voxels.
// fp8   : NanoVDB Fp8, the paper's 8-bit distances: quantum = (max - min) / 255,
//         error <= quantum / 2 <= halfWidth / 255 voxels (leaf values span at most
//         [-background, +background]).
// The bounds below add float rounding of the decode (a few ulps of the background).
#pragma once

#include <string>

namespace dmap {

enum class Encoding { Float, Half, Fp16, Fp8 };

/// Parses "float", "half", "fp16", "fp8"; throws UserError listing the valid names.
Encoding parseEncoding(const std::string& name, const std::string& where = "encoding");
const char* toString(Encoding e);
/// True for encodings that exist only in NanoVDB files (.nvdb).
bool isNanoOnly(Encoding e);
/// Worst-case absolute error of the stored distance, in voxels.
double errorBoundVoxels(Encoding e, double halfWidthVoxels, double voxelSize);
/// Throws UserError if encoding e cannot store a band of this size (half overflow).
void checkEncodingRange(Encoding e, double backgroundWorld);

} // namespace dmap
