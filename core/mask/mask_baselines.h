// mask_baselines.h: what surface nets are measured against, and the measurements.
//
// - voxelizeShape: a binary mask of an analytic shape (inside where the exact distance of
//   the voxel centre is < 0), for tests and the accuracy table;
// - gaussianSmooth: the mask blurred by a separable Gaussian (sigma in voxels per axis),
//   whose 0.5 level is the `gaussian` baseline;
// - signedEdt: the exact signed Euclidean distance transform of the mask on its own
//   (anisotropic) lattice, the `edt` baseline, and sampleLatticeBand to store it;
// - surfaceError / signAgreement: how far a distance grid's zero level lies from an exact
//   surface, and how faithfully its sign reproduces the mask at the mask's voxel centres.
// The OpenVDB templates these need (samplers, leaf iteration) live in the one translation
// unit mask_baselines.cpp.
#pragma once

#include "core/levelset/error_metrics.h"
#include "core/mesh/mesh_sdf.h"
#include "core/mask/surface_nets.h"

#include <openvdb/openvdb.h>

#include <string>
#include <vector>

namespace dmap {

/// Affine map from a mask's local frame (BinaryMask::position) to world coordinates.
struct MaskFrame {
    Mat3d linear = Mat3d::identity(); ///< columns: unit directions of the lattice axes
    Vec3d translation{0.0};
    Vec3d toWorld(const Vec3d& local) const { return linear * local + translation; }
};

/// Voxel centres at (index + offset) * spacing; the lattice covers the shape's bounds plus
/// padVoxels on every side.
BinaryMask voxelizeShape(const AnalyticSdf& sdf, const Vec3d& spacing, int padVoxels = 2);

/// Truncation of the Gaussian kernel, in sigmas (weights beyond are below 1e-4 of the peak).
constexpr double kGaussianRadiusSigmas = 4.0;

/// Mask (0/1) blurred by a Gaussian of sigmaVoxels along each axis (voxels beyond the dims
/// count as 0). Deterministic.
std::vector<float> gaussianSmooth(const BinaryMask& mask, double sigmaVoxels, bool threaded = true);

/// Signed distance (world units, negative inside) from every voxel centre to the nearest
/// centre of the other class, less half the smallest spacing so that adjacent inside and
/// outside centres interpolate to zero half-way. Voxels beyond the dims are outside.
std::vector<float> signedEdt(const BinaryMask& mask, bool threaded = true);

/// Stores a field sampled on the mask lattice (trilinear between centres, `outside`
/// beyond the dims) as a narrow-band level set with uniform voxels of voxelSize (world
/// units). The field must be about 1-Lipschitz (a distance): blocks are skipped by it.
openvdb::FloatGrid::Ptr sampleLatticeBand(const BinaryMask& mask, const MaskFrame& frame, const std::vector<float>& field,
                                          float outside, double voxelSize, double halfWidthVoxels, bool threaded = true);

struct SurfaceError {
    double meanAbs = 0.0, maxAbs = 0.0; ///< world units
    uint64_t samples = 0;
};

/// Exact distance at the zero crossings of `grid` along the edges between neighbouring
/// active voxels of opposite sign (linear interpolation): how far the surface the
/// distance map represents lies from the true one.
SurfaceError surfaceError(const openvdb::FloatGrid& grid, const ExactDistance& exact);

/// Exact distance at the vertices and triangle centroids of a mesh (world units).
SurfaceError meshError(const TriangleMesh& mesh, const ExactDistance& exact);

/// How faithfully a grid's sign reproduces a mask at the mask's voxel centres.
struct SignAgreement {
    double all = 1.0;      ///< fraction of centres in the lattice box grown by one voxel
    double boundary = 1.0; ///< fraction of boundary centres: set voxels with an unset
                           ///< 6-neighbour (beyond the dims counts as unset) and unset ones with a set 6-neighbour
    uint64_t boundaryVoxels = 0, boundaryWrong = 0;
};

/// Sign agreement of `grid` with the mask: trilinear value < 0 inside, > 0 outside.
SignAgreement signAgreement(const openvdb::FloatGrid& grid, const BinaryMask& mask, const MaskFrame& frame,
                            bool threaded = true);

struct SignRepair {
    uint64_t centres = 0;   ///< centres examined: those with a 26-neighbour of the other class
    uint64_t wrong = 0;     ///< of them, on the wrong side of (or within the margin of) zero before
    uint64_t left = 0;      ///< still wrong after the last pass (0 unless inside and outside conflict)
    uint64_t voxelsChanged = 0;
    int passes = 0;
};

/// Makes the trilinear value at every centre of the mask with a 26-neighbour of the
/// other class (signAgreement's boundary centres and the corners of surface cubes)
/// at least `margin` (world units) on the mask's side of zero: each
/// wrong centre moves the 8 grid values of its cell by the least change (along the
/// trilinear weights) that puts it there; passes repeat while a change undid a
/// neighbour, up to maxPasses. Values elsewhere are untouched; changed voxels are
/// activated and stay within +-background.
SignRepair repairBoundarySigns(openvdb::FloatGrid& grid, const BinaryMask& mask, const MaskFrame& frame, double margin,
                               int maxPasses = 16);

/// What `--method auto` picks for a mask, and why (docs/masks.md; the rule is fitted
/// to the mask accuracy table of docs/accuracy.md, where each pick is the lowest
/// mean distance error of its row but on the off-axis cube):
/// - spacing anisotropy (largest / smallest spacing) below kAutoAnisotropy: cesn,
///   the lowest error on every isotropic row;
/// - else by the mask's size in slices, radiusSlices = the radius of the ball of
///   its volume (inside voxels times the voxel volume) over the largest spacing:
///   >= kAutoEdtSlices: edt (large smooth objects, where the slices sample the
///   surface densely enough for the lattice distance); >= kAutoCesnSlices: cesn;
///   below: crossings (objects a slice or two thick, which the nets' volume
///   constraint fixes worst).
struct MethodChoice {
    std::string method;
    std::string rule;          ///< the branch of the rule taken, with its figures
    double anisotropy = 1.0;
    double radiusSlices = 0.0;
};
constexpr double kAutoAnisotropy = 1.5, kAutoEdtSlices = 3.0, kAutoCesnSlices = 0.75;
MethodChoice chooseMaskMethod(const BinaryMask& mask);

} // namespace dmap
