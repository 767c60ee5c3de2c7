// math.h: the small vector types every part of dmap shares. OpenVDB's math
// headers are header-only: using them does not link libopenvdb.
#pragma once

#include <openvdb/math/BBox.h>
#include <openvdb/math/Mat3.h>
#include <openvdb/math/Vec3.h>

namespace dmap {

using Vec3d = openvdb::math::Vec3<double>;
using BBoxd = openvdb::math::BBox<Vec3d>;
using Mat3d = openvdb::math::Mat3<double>;

} // namespace dmap
