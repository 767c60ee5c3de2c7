// start_depth.h: a per-pixel lower bound on the depth of an object's first
// crossing, rasterised from boxes (the start-depth prepass).
//
// The field along a ray is continuous and changes sign only inside a cell with
// corners of both signs. MarchAccel::startBoxes holds boxes that contain every
// such cell, given the property the marcher's tile leaps already rely on (a tile
// value of 2 voxels or more has no value of the other sign within sqrt(3) voxels),
// plus every tile the marcher would not leap. A ray cannot reach a box before t =
// the eye's distance to the box (perspective, axis-aligned index-to-world map),
// |c - eye| - R for the box's bounding sphere (centre c, radius R; rotated maps),
// or the smallest (corner - eye).forward (orthographic).
// The box's 8 projected corners give a screen rectangle, grown by a pixel, that
// holds every pixel whose rays can meet it (any position inside the pixel, so
// supersampled rays are covered). Each pixel keeps the smallest bound of the
// rectangles that cover it; +inf where none does: those rays cross nothing.
// An object's first march then starts at that bound, whatever the sign where the
// ray enters the grid (a camera inside an object included), which skips the
// empty-space traversal in front of the surface and starts next to it.
#pragma once

#include "render/camera.h"

#include "core/base/huge_pages.h"

#include <functional>
#include <vector>

namespace dmap {

/// Index-space box [lo, hi] (continuous coordinates).
struct IndexBoxD {
    Vec3d lo, hi;
};

/// Raster work above this many pixel updates per image pixel is not worth it (a
/// camera in the middle of the band): startDepths then returns false.
constexpr double kMaxStartRasterPerPixel = 24.0;

/// Pixels per raster cell side: each raster value covers a 2x2 pixel block (the
/// smallest bound over it), a quarter of the memory and of the fill work.
constexpr int kStartRasterCell = 2;

/// Index of pixel (x, y) of a W-wide image in the raster.
inline size_t startRasterIndex(int W, int x, int y) {
    return size_t(y / kStartRasterCell) * size_t((W + kStartRasterCell - 1) / kStartRasterCell) + size_t(x / kStartRasterCell);
}

/// The index-to-world map of a grid: world = origin + x * axis[0] + y * axis[1] + z * axis[2].
struct AffineMap {
    Vec3d origin{0.0};
    Vec3d axis[3] = {Vec3d(1, 0, 0), Vec3d(0, 1, 0), Vec3d(0, 0, 1)};
    Vec3d operator()(const Vec3d& p) const { return origin + axis[0] * p[0] + axis[1] * p[1] + axis[2] * p[2]; }
};

/// Per-pixel start depths (world t, rounded down) for one object; false (out
/// untouched) if the raster would cost too much. boxes(i) gives box i of n;
/// margin (world units) is subtracted from every bound.
bool startDepths(const Camera& cam, size_t n, const std::function<IndexBoxD(size_t)>& boxes, const AffineMap& toWorld,
                 double margin, bool threaded, HugeVector<float>& out);

} // namespace dmap
