#include "core/scene/animation.h"

#include "core/analytic/shapes.h"
#include "core/base/errors.h"

#include <cmath>

namespace dmap {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// Where `frame` falls among the keys' frames: segment i (keys i and i + 1) at
/// parameter t in [0, 1]; i = -1 or the last index when it lies outside.
template <class Key>
void locate(const std::vector<Key>& keys, double frame, int& i, double& t) {
    const int n = int(keys.size());
    if (frame <= keys.front().frame) {
        i = 0;
        t = 0.0;
        return;
    }
    if (frame >= keys.back().frame) {
        i = n - 1;
        t = 0.0;
        return;
    }
    i = 0;
    while (i + 1 < n && keys[size_t(i) + 1].frame <= frame) ++i;
    t = (frame - keys[size_t(i)].frame) / double(keys[size_t(i) + 1].frame - keys[size_t(i)].frame);
}

/// Value at segment i, parameter t, of the sequence v (one value per key).
template <class T>
T interpolate(const std::vector<T>& v, int i, double t, Interpolation how) {
    const int n = int(v.size());
    if (i >= n - 1 || t == 0.0) return v[size_t(i)];
    const T& p1 = v[size_t(i)];
    const T& p2 = v[size_t(i) + 1];
    if (how == Interpolation::Linear) return p1 + (p2 - p1) * t;
    const T& p0 = v[size_t(i > 0 ? i - 1 : i)];
    const T& p3 = v[size_t(i + 2 < n ? i + 2 : i + 1)];
    const double t2 = t * t, t3 = t2 * t;
    return (p1 * 2.0 + (p2 - p0) * t + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * t2 + (p1 * 3.0 - p0 - p2 * 3.0 + p3) * t3) * 0.5;
}

/// A unit vector perpendicular to the unit `axis`: +z projected off the axis, or
/// +x when the axis is nearly z.
Vec3d orbitStart(const Vec3d& axis) {
    Vec3d ref(0.0, 0.0, 1.0);
    if (std::abs(axis.dot(ref)) > 0.9) ref = Vec3d(1.0, 0.0, 0.0);
    Vec3d u = ref - axis * axis.dot(ref);
    return u / u.length();
}

CameraSpec orbitCamera(CameraSpec c, const CameraOrbit& o, const FrameRange& range, double frame) {
    const Vec3d axis = o.axis / o.axis.length();
    const Vec3d u = orbitStart(axis), w = axis.cross(u);
    const double frames = double(range.end - range.start + 1);
    const double angle = (o.startDeg + o.degrees * (frame - range.start) / frames) * kPi / 180.0;
    const double elev = o.elevationDeg * kPi / 180.0;
    const Vec3d dir = (u * std::cos(angle) + w * std::sin(angle)) * std::cos(elev) + axis * std::sin(elev);
    c.eye = o.center + dir * o.radius;
    c.lookAt = o.center;
    c.up = axis;
    return c;
}

CameraSpec keyedCamera(CameraSpec c, double frame) {
    // Each key's values, the omitted ones held from the key before.
    std::vector<Vec3d> eyes, looks, ups;
    std::vector<double> fovs;
    std::optional<Vec3d> eye = c.eye, look = c.lookAt;
    Vec3d up = c.up;
    double fov = c.fovDeg;
    for (const CameraKey& k : c.keys) {
        if (k.eye) eye = k.eye;
        if (k.lookAt) look = k.lookAt;
        if (k.up) up = *k.up;
        if (k.fovDeg) fov = *k.fovDeg;
        if (!eye || !look)
            throw UserError("camera key at frame " + std::to_string(k.frame) +
                            ": no eye or look_at yet; give both in the first key or on the camera");
        eyes.push_back(*eye);
        looks.push_back(*look);
        ups.push_back(up);
        fovs.push_back(fov);
    }
    int i = 0;
    double t = 0.0;
    locate(c.keys, frame, i, t);
    c.eye = interpolate(eyes, i, t, c.interpolation);
    c.lookAt = interpolate(looks, i, t, c.interpolation);
    c.up = interpolate(ups, i, t, c.interpolation);
    c.fovDeg = interpolate(fovs, i, t, c.interpolation);
    return c;
}

} // namespace

std::vector<int> frameList(const FrameRange& range) {
    std::vector<int> out;
    for (long long f = range.start; f <= range.end; f += range.step) out.push_back(int(f));
    return out;
}

CameraSpec cameraAtFrame(const CameraSpec& spec, const FrameRange& range, double frame) {
    CameraSpec c = spec;
    if (spec.orbit) c = orbitCamera(c, *spec.orbit, range, frame);
    else if (!spec.keys.empty()) c = keyedCamera(c, frame);
    c.orbit.reset();
    c.keys.clear();
    return c;
}

RigidMotion motionAtFrame(const ObjectMotion& m, double frame, const Vec3d& restCenter) {
    RigidMotion r;
    if (m.keys.empty()) return r;
    std::vector<Vec3d> moves, turns;
    Vec3d move(0.0), turn(0.0);
    for (const MotionKey& k : m.keys) {
        if (k.translate) move = *k.translate;
        if (k.rotationDeg) turn = *k.rotationDeg;
        moves.push_back(move);
        turns.push_back(turn);
    }
    int i = 0;
    double t = 0.0;
    locate(m.keys, frame, i, t);
    const Vec3d translate = interpolate(moves, i, t, m.interpolation);
    const Vec3d rotationDeg = interpolate(turns, i, t, m.interpolation);
    const Vec3d pivot = m.pivot ? *m.pivot : restCenter;
    r.rotation = rotationXYZ(rotationDeg);
    // world = R (x - pivot) + pivot + translate
    r.translation = pivot - r.rotation * pivot + translate;
    return r;
}

} // namespace dmap
