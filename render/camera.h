// camera.h: pinhole (perspective) and orthographic cameras, in world units.
//
// Image coordinates: pixel (x, y) covers [x, x+1) x [y, y+1), y grows downwards,
// pixel centres at x + 0.5. Perspective fov is horizontal (degrees); pixels are
// square, so the vertical extent follows from the aspect ratio. Orthographic
// `orthoWidth` is the horizontal extent of the view in world units.
// Ray directions are unit length; ray math is in double so scenes far from the
// origin (1e5 world units and more) keep sub-voxel precision.
#pragma once

#include "core/analytic/shapes.h"
#include "core/scene/scene.h"

namespace dmap {

struct Ray {
    Vec3d origin{0.0};
    Vec3d dir{0.0, 0.0, -1.0}; ///< unit length
    Vec3d operator()(double t) const { return origin + dir * t; }
};

struct Camera {
    bool orthographic = false;
    Vec3d eye{0.0, 0.0, 5.0};
    Vec3d lookAt{0.0};
    Vec3d forward{0.0, 0.0, -1.0}, right{1.0, 0.0, 0.0}, up{0.0, 1.0, 0.0}; ///< orthonormal
    double fovDeg = 30.0;     ///< horizontal, perspective
    double orthoWidth = 1.0;  ///< world units, orthographic
    int width = 512, height = 512;

    /// Ray through continuous image position (px, py), 0 <= px <= width.
    Ray ray(double px, double py) const { return ray(px, py, tanHalfFov()); }
    /// The same with tanHalfFov() computed once by the caller (per image, not per ray).
    Ray ray(double px, double py, double tanHalf) const;
    double tanHalfFov() const;
};

/// Builds the camera of `spec` for a width x height image. Missing parts are
/// filled from `sceneBounds` (world units): no look-at -> the box centre; no eye
/// -> a viewpoint along kAutoViewDirection that frames the whole box; no
/// orthographic width -> the box's extent. Throws UserError for a degenerate
/// camera (eye == look-at, up parallel to the view, fov outside (0, 180)).
Camera makeCamera(const CameraSpec& spec, int width, int height, const BBoxd& sceneBounds);

} // namespace dmap
