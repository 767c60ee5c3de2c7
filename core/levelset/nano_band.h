// nano_band.h: an analytic narrow band written straight into a NanoVDB grid.
//
// Why: `dmap convert shape.json -o s.nvdb --encoding fp8` used to sample the band
// into an OpenVDB float grid (about 4 bytes per voxel of every leaf, plus the
// tree) and then convert it, so a billion-voxel 8-bit map needed the float grid's
// memory first. Here the band is sampled twice, leaf by leaf, and never held as
// floats: a first pass counts each 128^3 block's leaves (the NanoVDB layout then
// follows), a second samples each leaf again into one reused scratch leaf and
// encodes it into its place in the NanoVDB buffer. The peak is the NanoVDB grid
// itself plus a few bytes per leaf.
//
// The result is byte for byte toNano(*sampleNarrowBand(sdf, vs, hw), e,
// NanoUse::File) with the grid named `name`: the same leaves in the same order,
// OpenToNanoVDB's node layout and quantisation (no dithering), then NanoVDB's own
// gridStats and checksum (tested in tests/test_nano_band.cpp).
#pragma once

#include "core/analytic/shapes.h"
#include "core/grid/encoding.h"
#include "core/grid/nano_handle.h"
#include "core/levelset/error_metrics.h"
#include "core/levelset/narrowband.h"

#include <string>

namespace dmap {

/// Bytes sampleNarrowBandNano needs, estimated from the surface area before
/// anything is allocated.
double estimateNanoBandBytes(double surfaceAreaWorld, double voxelSize, double halfWidthVoxels, Encoding e);

/// The narrow band of sampleNarrowBand as a NanoVDB grid of encoding e (Float,
/// Fp16 or Fp8; UserError otherwise), level-set class, named `name`. stats: as
/// sampleNarrowBand's counts (its error fields stay 0: the error of what is stored
/// is `stored`). stored: |stored - exact| over the active voxels, the values
/// read back from the NanoVDB grid (what measureNanoError reports). Throws
/// ResourceError if the estimate exceeds the memory budget.
NanoHandle sampleNarrowBandNano(const AnalyticSdf& sdf, double voxelSize, double halfWidthVoxels, Encoding e,
                                const std::string& name, bool threaded = true, BandStats* stats = nullptr,
                                ErrorStats* stored = nullptr);

} // namespace dmap
