// animation.h: the scene's camera and rigid object motion evaluated at a frame.
// Keys interpolate linearly or by a uniform Catmull-Rom spline through the key
// values (end keys repeated); before the first key and after the last the end
// key holds. Motion is applied to rays (the grid's index-to-world map), never
// by resampling a grid.
#pragma once

#include "core/scene/scene.h"

#include <vector>

namespace dmap {

/// The frame numbers of `range` in order: start, start + step, ... <= end.
std::vector<int> frameList(const FrameRange& range);

/// The still camera of `spec` at `frame` (spec itself if it is not animated).
/// An orbit's angle uses `range` (the scene's frames). Throws UserError if the
/// keys leave the eye or look-at undefined.
CameraSpec cameraAtFrame(const CameraSpec& spec, const FrameRange& range, double frame);

/// World = rotation * rest + translation.
struct RigidMotion {
    Mat3d rotation = Mat3d::identity();
    Vec3d translation{0.0};
    bool identity() const { return rotation == Mat3d::identity() && translation == Vec3d(0.0); }
};

/// The motion of an object at `frame`; `restCenter` is the pivot when the
/// motion names none (the centre of the object's bounding box at rest).
RigidMotion motionAtFrame(const ObjectMotion& motion, double frame, const Vec3d& restCenter);

} // namespace dmap
