// mesh_band.h: dmap's own exact narrow band of a triangle mesh (the default engine
// behind meshToNarrowBand; OpenVDB's meshToVolume stays selectable for comparison).
//
// Distances. Every 8^3 leaf block within reach of a triangle gets the list of
// triangles whose distance from the block centre is at most halfWidth plus the
// block's half-diagonal: no triangle nearer than halfWidth to a voxel of the block
// can be missing (triangle inequality). Each 4^3 sub-block narrows that list the
// same way and sorts it by distance from its centre; a voxel then visits the list in
// that order, skipping triangles whose bounding sphere is farther than the best
// distance so far and stopping once the sub-block bound proves no later triangle can
// be closer. Every band value is the exact point-triangle distance (double, rounded
// once to float); nothing is propagated or repaired.
//
// Sign (for closed meshes). Along every lattice line parallel to z through voxel
// centres (x, y integer), the crossings with the triangles are found with SDFGen's
// tie-breaking 2D orientation test (a line through an edge or vertex is counted by
// exactly one of the triangles sharing it), each with the sign of the triangle's
// z-normal. The winding number at a voxel is the signed count of the crossings above
// it; inside is winding != 0, so overlapping shells give their union, nested shells
// of one orientation a solid, an inverted inner shell a cavity, and a mesh oriented
// inward as a whole still a solid. The exterior (and interior) beyond the band leaves
// comes from OpenVDB's signed flood fill of those leaves.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace dmap {

struct ExactBandOptions {
    double voxelSize = 1.0;  ///< world units
    double halfWidth = 3.0;  ///< voxels
    bool raySign = true;     ///< sign by ray crossings (closed meshes); false: unsigned
    bool threaded = true;
};

struct ExactBandStats {
    uint64_t leafCandidates = 0; ///< (leaf, triangle) pairs after the distance test
    uint64_t crossings = 0;      ///< lattice-line crossings used for the sign
    double binSeconds = 0, distanceSeconds = 0, signSeconds = 0;
};

/// Bytes the engine needs beyond the band itself for this mesh (an upper bound from
/// the triangles' slabs, cheap to compute; for the memory check before allocating).
double exactBandScratchBytes(const std::vector<openvdb::Vec3d>& indexPoints,
                             const std::vector<openvdb::Vec3I>& triangles, double halfWidth);

/// Builds the band from index-space points (world / voxelSize). Triangles must have
/// valid indices. Level-set conventions: background = halfWidth * voxelSize, active
/// voxels exactly those with distance < background, interior at -background (when
/// raySign), transform scaled by voxelSize.
openvdb::FloatGrid::Ptr exactMeshBand(const std::vector<openvdb::Vec3d>& indexPoints,
                                      const std::vector<openvdb::Vec3I>& triangles, const ExactBandOptions& options,
                                      ExactBandStats* stats = nullptr);

} // namespace dmap
