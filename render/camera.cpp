#include "render/camera.h"

#include "core/base/errors.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace dmap {
namespace {

/// Direction from the look-at point to the eye when the scene gives no eye: above,
/// to the right and in front (+z), so the default lights (camera-relative) light
/// the visible side.
const Vec3d kAutoViewDirection(0.45, 0.35, 1.0);
/// Margin around the framed bounding sphere, so silhouettes do not touch the border.
constexpr double kFrameMargin = 1.08;

std::string str(const Vec3d& v) {
    std::ostringstream s;
    s << v[0] << "," << v[1] << "," << v[2];
    return s.str();
}

} // namespace

double Camera::tanHalfFov() const { return std::tan(0.5 * fovDeg * M_PI / 180.0); }

Ray Camera::ray(double px, double py, double k) const {
    const double sx = 2.0 * px / double(width) - 1.0;            // -1 .. 1, left to right
    const double sy = (double(height) - 2.0 * py) / double(width); // square pixels, up positive
    Ray r;
    if (orthographic) {
        const double half = 0.5 * orthoWidth;
        r.origin = eye + right * (sx * half) + up * (sy * half);
        r.dir = forward;
    } else {
        r.origin = eye;
        Vec3d d = forward + right * (sx * k) + up * (sy * k);
        r.dir = d * (1.0 / d.length());
    }
    return r;
}

Camera makeCamera(const CameraSpec& spec, int width, int height, const BBoxd& bounds) {
    if (width < 1 || height < 1) throw UserError("image size must be at least 1x1");
    Camera c;
    c.width = width;
    c.height = height;
    c.orthographic = spec.orthographic;
    c.fovDeg = spec.fovDeg;
    if (!c.orthographic && !(c.fovDeg > 0.0 && c.fovDeg < 180.0))
        throw UserError("camera fov " + std::to_string(c.fovDeg) + " degrees is out of range; valid: 0 < fov < 180");
    const bool haveBox = bounds.min()[0] <= bounds.max()[0];
    const Vec3d centre = haveBox ? (bounds.min() + bounds.max()) * 0.5 : Vec3d(0.0);
    const double radius = haveBox ? std::max(0.5 * (bounds.max() - bounds.min()).length(), 1e-9) : 1.0;
    c.lookAt = spec.lookAt ? *spec.lookAt : centre;
    const double aspect = double(width) / double(height);
    if (spec.eye) {
        c.eye = *spec.eye;
    } else {
        const Vec3d dir = kAutoViewDirection / kAutoViewDirection.length();
        double dist;
        if (c.orthographic) {
            dist = 2.0 * radius + 1.0;
        } else {
            const double halfH = 0.5 * c.fovDeg * M_PI / 180.0;
            const double halfV = std::atan(std::tan(halfH) / aspect);
            dist = kFrameMargin * radius / std::sin(std::min(halfH, halfV));
        }
        c.eye = c.lookAt + dir * dist;
    }
    Vec3d f = c.lookAt - c.eye;
    if (!(f.length() > 0.0))
        throw UserError("camera eye and look_at are the same point (" + str(c.eye) + "); give distinct points");
    c.forward = f / f.length();
    Vec3d up = spec.up;
    Vec3d r = c.forward.cross(up);
    if (!(r.length() > 1e-9 * up.length()) || !(up.length() > 0.0))
        throw UserError("camera up (" + str(up) + ") is zero or parallel to the view direction; give an up vector across the view");
    c.right = r / r.length();
    c.up = c.right.cross(c.forward);
    if (spec.width) {
        if (!(*spec.width > 0.0)) throw UserError("orthographic width must be > 0 world units");
        c.orthoWidth = *spec.width;
    } else {
        c.orthoWidth = kFrameMargin * 2.0 * radius * std::max(1.0, aspect);
    }
    return c;
}

} // namespace dmap
