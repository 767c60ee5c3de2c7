// nano.h: OpenVDB FloatGrid -> NanoVDB grid (float, Fp16 or Fp8) and back.
//
// Fp16/Fp8 quantize each leaf as code * quantum + minimum (NanoVDB's FpN with
// rounding, no dithering), error <= quantum / 2; see encoding.h for the bound in
// voxels. The grid name, class and transform are kept.
#pragma once

#include "core/grid/encoding.h"
#include "core/grid/nano_handle.h"

#include <openvdb/openvdb.h>

#include <string>

namespace dmap {

/// What a converted grid is for: a file (full statistics and checksum) or the
/// renderer in memory (node bounding boxes only, no checksum: faster).
enum class NanoUse { File, Render };

/// Converts a float grid; encoding must be Float, Fp16 or Fp8 (UserError otherwise).
NanoHandle toNano(const openvdb::FloatGrid& grid, Encoding encoding, NanoUse use = NanoUse::File);

/// The values a NanoVDB float, Fp16 or Fp8 grid stores, decoded into a FloatGrid
/// of the same topology; null for other grid types.
openvdb::FloatGrid::Ptr fromNano(const NanoHandle& handle);

/// Text naming the first NaN or infinite value of the grid (background, tiles,
/// voxels, active or not), e.g. "value nan at voxel (1, 2, 3)", or "" if none.
std::string describeNonFinite(const openvdb::FloatGrid& grid);

} // namespace dmap
