// normal_field.h: the extra fields of the paper's Figure 5 normal estimators.
//
// `binary`: the 0/1 inside mask sampled at voxel centres (1 where the stored
// distance is negative). `gaussian N`: that mask convolved with a separable
// Gaussian of support N voxels (N = 7, 13, 19; sigma = (N - 1) / 6 voxels, so the
// support spans +-3 sigma; the kernel is normalised after truncation). Normals are
// then the paper's central difference (one voxel apart) of the trilinearly
// interpolated field, negated because the mask is 1 inside. The field is a dense
// block over the grid's active bounding box padded by the kernel radius plus two
// voxels; outside it the mask is 0. Built only for objects that ask for it.
#pragma once

#include "core/grid/nano_handle.h"
#include "core/analytic/shapes.h"
#include "core/scene/scene.h"

#include <array>
#include <memory>
#include <vector>

namespace dmap {

class NormalField {
public:
    NormalField(std::array<int, 3> origin, std::array<int, 3> dims, std::vector<float> values);
    /// Trilinear value at an index-space position (voxel centres at integers).
    double sample(const Vec3d& ijk) const;
    /// Outward direction (not normalised) at an index-space position: minus the
    /// central difference, one voxel apart, of the trilinear field.
    Vec3d outward(const Vec3d& ijk) const;
    const std::array<int, 3>& origin() const { return mOrigin; }
    const std::array<int, 3>& dims() const { return mDims; }
    double at(int i, int j, int k) const; ///< voxel value, 0 outside the block

private:
    std::array<int, 3> mOrigin, mDims;
    std::vector<float> mValues; // x fastest
};

/// Builds the field of `spec` (Binary or Gaussian) for a float/Fp16/Fp8 grid.
/// Throws ResourceError if the dense block would exhaust memory, UserError for a
/// Gaussian support other than 7, 13 or 19.
std::shared_ptr<const NormalField> buildNormalField(const NanoHandle& handle, const NormalsSpec& spec,
                                                    bool threaded = true);

} // namespace dmap
