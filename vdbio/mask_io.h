// mask_io.h: segmentation volumes (NIfTI-1, NRRD, raw) -> voxel values and their world frame.
//
// - NIfTI-1 .nii / .nii.gz through Debian's libniftiio (nifti_clib). World = the sform when
//   its code is > 0, else the qform when its code is > 0, else index * pixdim; RAS
//   millimetres as stored, no LPS flip. scl_slope/scl_inter are applied when set.
// - NRRD .nrrd / .nhdr (attached or detached data, raw or gzip encoding, any endianness):
//   a small header reader of our own (see docs/masks.md for why). World = space origin +
//   index * space directions, else index * spacings.
// - raw .raw / .raw.gz: dims, spacing and type from the command line; world = index * spacing.
// Sizes claimed by a header are checked against the file and the memory budget before
// anything is allocated. Every failure is a UserError naming the file and the problem.
#pragma once

#include "vdbio/scene_file.h"

#include "core/analytic/shapes.h"
#include "core/base/huge_pages.h"

#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace dmap {

struct MaskVolume {
    std::array<int, 3> dims{0, 0, 0};
    HugeVector<float> values;   ///< x fastest; labels are exact up to 2^24
    Mat3d axes = Mat3d::identity(); ///< column a: world step of one voxel along index axis a
    Vec3d origin{0.0};               ///< world position of voxel (0, 0, 0)
    std::string format;              ///< e.g. "NIfTI-1 uint8", for messages and metadata
    bool integerValued = true;       ///< every value is an integer (labels possible)
};

/// Reads a mask volume; the kind comes from the extension. Throws UserError.
MaskVolume readMaskVolume(const MaskSource& source);

} // namespace dmap
