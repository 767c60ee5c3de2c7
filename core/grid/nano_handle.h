// nano_handle.h: NanoVDB grids in memory (float, Fp16 or Fp8), without OpenVDB.
//
// What the renderer and the .nvdb reader need; the OpenVDB -> NanoVDB conversion
// is nano.h. Nothing here needs libopenvdb, so the renderer (render/, linked
// without it) can use it.
#pragma once

#include "core/grid/encoding.h"

#include <nanovdb/util/GridHandle.h>
#include <nanovdb/util/HostBuffer.h>

#include <cstddef>
#include <string>

namespace dmap {

using NanoHandle = nanovdb::GridHandle<nanovdb::HostBuffer>;

/// Encoding of a NanoVDB float-family grid handle (Float, Fp16, Fp8); throws
/// UserError for other value types.
Encoding nanoEncoding(const NanoHandle& handle);

/// The background value (world units) of a float, Fp16 or Fp8 grid; 0 for others.
double nanoBackground(const NanoHandle& handle);

/// Index in [0, n) of the first value that is NaN or infinite, or n.
size_t firstNonFinite(const float* values, size_t n);

/// Text naming the first NaN or infinite value a float, Fp16 or Fp8 grid stores
/// (background, tile values, leaf values; Fp16/Fp8 leaves' minimum and quantum),
/// e.g. "value nan at voxel (17, 19, 31)", or "" if every value is finite. The grid
/// must be structurally valid.
std::string describeNonFinite(const NanoHandle& handle);

/// The error for a file whose grid (name, or "" if unknown) stores `what` (as the
/// describeNonFinite functions put it).
std::string nonFiniteMessage(const std::string& file, const std::string& grid, const std::string& what);

} // namespace dmap
