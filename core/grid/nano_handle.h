// nano_handle.h: NanoVDB grids in memory (float, Fp16 or Fp8), without OpenVDB.
//
// What the renderer and the .nvdb reader need; the OpenVDB -> NanoVDB conversion
// is nano.h. Nothing here needs libopenvdb, so the renderer (render/, linked
// without it) can use it.
#pragma once

#include "core/grid/encoding.h"

#include <nanovdb/util/GridHandle.h>
#include <nanovdb/util/HostBuffer.h>

namespace dmap {

using NanoHandle = nanovdb::GridHandle<nanovdb::HostBuffer>;

/// Encoding of a NanoVDB float-family grid handle (Float, Fp16, Fp8); throws
/// UserError for other value types.
Encoding nanoEncoding(const NanoHandle& handle);

} // namespace dmap
