// mesh_error.h: error of a mesh's distance grid against distances computed
// independently of the conversion (core/mesh/mesh_bvh.h, not OpenVDB's mesh-to-volume).
//
// Samples: every k-th active voxel in tree order, k = floor(active / kMeshErrorSamples),
// so that kMeshErrorSamples to twice that many voxels are compared (all of them if the
// band is smaller).
// Distance error: | |stored value| - exact unsigned distance | at the voxel centre,
// in voxels. Sign agreement: the fraction of samples whose sign (value < 0) matches
// the generalized winding number (> 1/2) of the triangles the sign used: the mesh
// as given, or, where the conversion dropped duplicate triangles or re-oriented
// patches (MeshBandResult::signTriangles), those triangles; then the agreement with
// the mesh as given is reported too (a flipped triangle's own solid angle counts
// against its neighbours there). Samples on a triangle, closer than kOnSurfaceVoxels,
// are left out. The winding reference is the exact sum over all triangles when
// triangles x samples <= kExactWindingBudget, else the hierarchical sum with the
// tight opening ratio kReferenceBeta (tests check it against the exact sum).
#pragma once

#include "core/mesh/mesh_sdf.h"

#include <cstdint>
#include <string>

namespace dmap {

/// At least this many samples, as the convert report documents (docs/meshes.md).
constexpr uint64_t kMeshErrorSamples = 10000;
/// Samples closer to a triangle than this (voxels) lie on the surface, where the
/// winding number is 1/2 and a sign means nothing: left out of the sign agreement.
constexpr double kOnSurfaceVoxels = 1e-4;
/// Most triangle-sample pairs the exact reference sums; beyond them the hierarchical
/// sum keeps the check's cost bounded.
constexpr double kExactWindingBudget = 2.0e7;
/// Opening ratio of the reference winding number when the exact sum is too costly:
/// twice the conversion's, so the two approximations are not the same sum.
constexpr double kReferenceBeta = 4.0;

struct MeshErrorStats {
    double maxAbsVoxels = 0.0;
    double meanAbsVoxels = 0.0;
    uint64_t samples = 0;
    double signAgreement = -1.0; ///< -1: not measured (unsigned grids)
    std::string signReference;   ///< "exact" or "hierarchical beta 4", and which triangles
    double signAgreementAsGiven = -1.0; ///< with signTriangles: against the mesh as given, else -1
};

/// Compares `grid` (voxel size vs) with the mesh (see the file comment).
/// signTriangles: MeshBandResult::signTriangles (empty: the mesh's own).
MeshErrorStats measureMeshBandError(const openvdb::FloatGrid& grid, const TriangleMesh& mesh,
                                    bool measureSign, bool threaded = true,
                                    const std::vector<openvdb::Vec3I>& signTriangles = {});

} // namespace dmap
