// narrowband.h: exact analytic distances sampled into a sparse narrow-band level set.
//
// Guarantees of sampleNarrowBand():
// - an openvdb::FloatGrid of class GRID_LEVEL_SET, linear transform with uniform
//   voxels of voxelSize world units, voxel centres at index * voxelSize;
// - every voxel whose exact distance d satisfies |d| < halfWidth * voxelSize is
//   active and holds float(d) (world units, rounding error <= 2^-24 |d|);
// - every other voxel reads +background outside and -background inside
//   (background = halfWidth * voxelSize): interior regions are inactive tiles at
//   -background, so an inside/outside query is right anywhere;
// - cost grows with the surface area: blocks (4096^3, 128^3, 8^3 voxels) whose
//   centre distance exceeds their half-diagonal plus the band are skipped or
//   filled as one tile, never visited voxel by voxel (exact because the SDF is
//   1-Lipschitz);
// - deterministic: threaded and serial runs give identical trees.
#pragma once

#include "core/analytic/shapes.h"

#include <openvdb/openvdb.h>

#include <cstdint>

namespace dmap {

struct BandStats {
    uint64_t leafNodes = 0;
    uint64_t activeVoxels = 0;
    uint64_t insideVoxels = 0; ///< voxel centres with d < 0, counting interior tiles
    uint64_t tiles = 0;        ///< interior tiles of any level
    uint64_t evaluations = 0;  ///< SDF evaluations made (the cost measure)
    /// |stored - exact| over all active voxels, in voxels, measured while sampling:
    /// stored is float(d), or half(float(d)) when the grid will be saved as half.
    double maxErrorVoxels = 0.0;
    double meanErrorVoxels = 0.0;
};

/// Upper-bound style estimate of the memory a band needs, from the surface area,
/// before anything is allocated (bytes).
double estimateBandBytes(double surfaceAreaWorld, double voxelSize, double halfWidthVoxels);

/// Checks voxelSize (finite, > 0), halfWidth (0.5 .. 256 voxels) and that the
/// shape's index coordinates fit; throws UserError naming the bad value.
void validateBandRequest(const BBoxd& worldBounds, double voxelSize, double halfWidthVoxels);

/// Samples the exact SDF into a narrow band (see the file comment). If no voxel
/// centre lies inside the shape the grid is returned empty (stats.insideVoxels == 0);
/// the caller decides how to warn. Throws ResourceError if the estimate exceeds the
/// memory budget.
/// `halfStorage` measures the error as the grid will be stored with half floats.
openvdb::FloatGrid::Ptr sampleNarrowBand(const AnalyticSdf& sdf, double voxelSize,
                                         double halfWidthVoxels, bool threaded = true,
                                         BandStats* stats = nullptr, bool halfStorage = false);

} // namespace dmap
