#include "core/analytic/shapes.h"

#include "core/base/errors.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <sstream>
#include <type_traits>

namespace dmap {
namespace {

constexpr double kPi = 3.14159265358979323846;

enum Kind { kSphere = 0, kTorus = 1, kBox = 2, kTetra = 3 };

std::string vecStr(const Vec3d& v) {
    std::ostringstream s;
    s << "(" << v[0] << ", " << v[1] << ", " << v[2] << ")";
    return s.str();
}

/// Unit vector; OpenVDB's normalize() leaves vectors shorter than 1e-7 as they
/// are, which just outside a box face would return a tiny, non-unit normal.
Vec3d unit(const Vec3d& v) {
    const double l = v.length();
    return l > 0.0 ? v / l : v;
}

bool finite(const Vec3d& v) {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

void require(bool ok, const std::string& what) {
    if (!ok) throw UserError(what);
}

void requireFinite(const Vec3d& v, const char* shape, const char* field) {
    require(finite(v), std::string(shape) + " " + field + " " + vecStr(v) +
                           " must be three finite numbers");
}

void requirePositive(double v, const char* shape, const char* field) {
    std::ostringstream s;
    s << shape << " " << field << " is " << v << "; it must be a finite number > 0";
    require(std::isfinite(v) && v > 0.0, s.str());
}

Vec3d perpendicular(const Vec3d& a) {
    const Vec3d t = std::abs(a[0]) < 0.9 ? Vec3d(1, 0, 0) : Vec3d(0, 1, 0);
    Vec3d p = a.cross(t);
    p.normalize();
    return p;
}

} // namespace

Mat3d rotationXYZ(const Vec3d& deg) {
    const double rx = deg[0] * kPi / 180.0, ry = deg[1] * kPi / 180.0, rz = deg[2] * kPi / 180.0;
    const double cx = std::cos(rx), sx = std::sin(rx);
    const double cy = std::cos(ry), sy = std::sin(ry);
    const double cz = std::cos(rz), sz = std::sin(rz);
    // Column-vector convention: v' = M * v. OpenVDB's Mat3 operator* (Mat3, Vec3) is M*v.
    const Mat3d Rx(1.0, 0.0, 0.0, 0.0, cx, -sx, 0.0, sx, cx);
    const Mat3d Ry(cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy);
    const Mat3d Rz(cz, -sz, 0.0, sz, cz, 0.0, 0.0, 0.0, 1.0);
    return Rz * Ry * Rx;
}

double pointTriangleDistance(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c,
                             Vec3d* closest) {
    const Vec3d q = closestPointOnTriangle(p, a, b, c);
    if (closest) *closest = q;
    return (p - q).length();
}

AnalyticSdf::AnalyticSdf(const ShapeParams& params) : mParams(params), mKind(int(params.index())) {
    if (auto* s = std::get_if<Sphere>(&mParams)) {
        requireFinite(s->center, "sphere", "center");
        requirePositive(s->radius, "sphere", "radius");
        mBounds = BBoxd(s->center - Vec3d(s->radius), s->center + Vec3d(s->radius));
    } else if (auto* t = std::get_if<Torus>(&mParams)) {
        requireFinite(t->center, "torus", "center");
        requireFinite(t->axis, "torus", "axis");
        requirePositive(t->minorRadius, "torus", "minor_radius");
        requirePositive(t->majorRadius, "torus", "major_radius");
        if (!(t->minorRadius < t->majorRadius)) {
            std::ostringstream s;
            s << "torus minor_radius " << t->minorRadius << " must be smaller than major_radius "
              << t->majorRadius << " (a ring torus: 0 < minor_radius < major_radius)";
            throw UserError(s.str());
        }
        require(t->axis.length() > 0, "torus axis must be a non-zero vector, e.g. [0, 1, 0]");
        mAxis = t->axis / t->axis.length();
        Vec3d ext;
        for (int i = 0; i < 3; ++i)
            ext[i] = t->minorRadius + t->majorRadius * std::sqrt(std::max(0.0, 1.0 - mAxis[i] * mAxis[i]));
        mBounds = BBoxd(t->center - ext, t->center + ext);
    } else if (auto* b = std::get_if<Box>(&mParams)) {
        requireFinite(b->center, "box", "center");
        requireFinite(b->rotationDeg, "box", "rotation_deg");
        for (int i = 0; i < 3; ++i) requirePositive(b->size[i], "box", "size component");
        mHalf = b->size * 0.5;
        mLocalToWorld = rotationXYZ(b->rotationDeg);
        mWorldToLocal = mLocalToWorld.transpose();
        Vec3d ext(0.0);
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) ext[i] += std::abs(mLocalToWorld(i, j)) * mHalf[j];
        mBounds = BBoxd(b->center - ext, b->center + ext);
    } else if (auto* h = std::get_if<Tetrahedron>(&mParams)) {
        requireFinite(h->center, "tetrahedron", "center");
        requireFinite(h->rotationDeg, "tetrahedron", "rotation_deg");
        requirePositive(h->edge, "tetrahedron", "edge");
        mLocalToWorld = rotationXYZ(h->rotationDeg);
        mWorldToLocal = mLocalToWorld.transpose();
        const double s = h->edge / (2.0 * std::sqrt(2.0));
        mVerts = {Vec3d(1, 1, 1) * s, Vec3d(1, -1, -1) * s, Vec3d(-1, 1, -1) * s,
                  Vec3d(-1, -1, 1) * s};
        mInradius = h->edge / (2.0 * std::sqrt(6.0));
        BBoxd bb;
        for (int i = 0; i < 4; ++i) {
            Vec3d n = -mVerts[i];
            n.normalize();
            mFaceN[i] = n; // face opposite vertex i
            bb.expand(h->center + mLocalToWorld * mVerts[i]);
        }
        mBounds = bb;
    }
}

template <int Kind>
double AnalyticSdf::distanceK(const Vec3d& p) const {
    if constexpr (Kind == kSphere) {
        const auto& s = *std::get_if<Sphere>(&mParams);
        return (p - s.center).length() - s.radius;
    } else if constexpr (Kind == kTorus) {
        const auto& t = *std::get_if<Torus>(&mParams);
        const Vec3d q = p - t.center;
        const double h = q.dot(mAxis);
        const double rho = (q - mAxis * h).length();
        return std::hypot(rho - t.majorRadius, h) - t.minorRadius;
    } else if constexpr (Kind == kBox) {
        const auto& b = *std::get_if<Box>(&mParams);
        const Vec3d l = mWorldToLocal * (p - b.center);
        const Vec3d q(std::abs(l[0]) - mHalf[0], std::abs(l[1]) - mHalf[1], std::abs(l[2]) - mHalf[2]);
        const Vec3d o(std::max(q[0], 0.0), std::max(q[1], 0.0), std::max(q[2], 0.0));
        return o.length() + std::min(std::max(q[0], std::max(q[1], q[2])), 0.0);
    } else {
        const auto& h = *std::get_if<Tetrahedron>(&mParams);
        const Vec3d l = mWorldToLocal * (p - h.center);
        double planeMax = -1e300;
        for (int i = 0; i < 4; ++i) planeMax = std::max(planeMax, l.dot(mFaceN[i]) - mInradius);
        if (planeMax <= 0.0) return planeMax; // inside a convex solid: nearest face plane
        double d = 1e300;
        for (int i = 0; i < 4; ++i)
            d = std::min(d, pointTriangleDistance(l, mVerts[(i + 1) % 4], mVerts[(i + 2) % 4],
                                                  mVerts[(i + 3) % 4]));
        return d;
    }
}

double AnalyticSdf::distance(const Vec3d& p) const {
    switch (mKind) {
    case kSphere: return distanceK<kSphere>(p);
    case kTorus: return distanceK<kTorus>(p);
    case kBox: return distanceK<kBox>(p);
    default: return distanceK<kTetra>(p);
    }
}

void AnalyticSdf::distanceRowZ(double x, double y, int k0, double vs, int n, double* out) const {
    auto row = [&](auto kind) {
        constexpr int K = decltype(kind)::value;
        for (int i = 0; i < n; ++i) out[i] = distanceK<K>(Vec3d(x, y, (k0 + i) * vs));
    };
    switch (mKind) {
    case kSphere: {
        // Sphere rows share x^2 + y^2; only z changes.
        const auto& s = *std::get_if<Sphere>(&mParams);
        const double dx = x - s.center[0], dy = y - s.center[1];
        const double xy = dx * dx + dy * dy;
        for (int i = 0; i < n; ++i) {
            const double dz = (k0 + i) * vs - s.center[2];
            out[i] = std::sqrt(xy + dz * dz) - s.radius;
        }
        break;
    }
    case kTorus: row(std::integral_constant<int, kTorus>()); break;
    case kBox: row(std::integral_constant<int, kBox>()); break;
    default: row(std::integral_constant<int, kTetra>()); break;
    }
}

Vec3d AnalyticSdf::normal(const Vec3d& p) const {
    switch (mKind) {
    case kSphere: {
        Vec3d q = p - std::get<Sphere>(mParams).center;
        const double l = q.length();
        return l > 0 ? q / l : Vec3d(0, 1, 0);
    }
    case kTorus: {
        const auto& t = std::get<Torus>(mParams);
        const Vec3d q = p - t.center;
        const double h = q.dot(mAxis);
        Vec3d radial = q - mAxis * h;
        const double rho = radial.length();
        radial = rho > 0 ? radial / rho : perpendicular(mAxis);
        Vec3d n = q - radial * t.majorRadius;
        const double l = n.length();
        return l > 0 ? n / l : radial;
    }
    case kBox: {
        const auto& b = std::get<Box>(mParams);
        const Vec3d l = mWorldToLocal * (p - b.center);
        Vec3d q, n(0.0);
        for (int i = 0; i < 3; ++i) q[i] = std::abs(l[i]) - mHalf[i];
        if (q[0] > 0 || q[1] > 0 || q[2] > 0) {
            for (int i = 0; i < 3; ++i) n[i] = std::max(q[i], 0.0) * (l[i] < 0 ? -1.0 : 1.0);
            n = unit(n);
        } else {
            const int a = q[0] >= q[1] ? (q[0] >= q[2] ? 0 : 2) : (q[1] >= q[2] ? 1 : 2);
            n[a] = l[a] < 0 ? -1.0 : 1.0;
        }
        return mLocalToWorld * n;
    }
    default: {
        const auto& h = std::get<Tetrahedron>(mParams);
        const Vec3d l = mWorldToLocal * (p - h.center);
        int best = 0;
        double planeMax = -1e300;
        for (int i = 0; i < 4; ++i) {
            const double d = l.dot(mFaceN[i]) - mInradius;
            if (d > planeMax) planeMax = d, best = i;
        }
        Vec3d n = mFaceN[best];
        if (planeMax > 0.0) {
            double dmin = 1e300;
            Vec3d cp(0.0), c(0.0);
            for (int i = 0; i < 4; ++i) {
                const double d = pointTriangleDistance(l, mVerts[(i + 1) % 4],
                                                       mVerts[(i + 2) % 4], mVerts[(i + 3) % 4], &c);
                if (d < dmin) dmin = d, cp = c;
            }
            // Off a face the gradient is (p - closest)/|p - closest|; on the surface
            // itself (dmin ~ 0) that is undefined and the face normal serves.
            if (dmin > 1e-12 * h.edge) n = (l - cp) / dmin;
        }
        return mLocalToWorld * n;
    }
    }
}

double AnalyticSdf::surfaceArea() const {
    switch (mKind) {
    case kSphere: {
        const double r = std::get<Sphere>(mParams).radius;
        return 4.0 * kPi * r * r;
    }
    case kTorus: {
        const auto& t = std::get<Torus>(mParams);
        return 4.0 * kPi * kPi * t.majorRadius * t.minorRadius;
    }
    case kBox: {
        const Vec3d& s = std::get<Box>(mParams).size;
        return 2.0 * (s[0] * s[1] + s[1] * s[2] + s[2] * s[0]);
    }
    default: {
        const double a = std::get<Tetrahedron>(mParams).edge;
        return std::sqrt(3.0) * a * a;
    }
    }
}

std::string AnalyticSdf::describe() const {
    std::ostringstream s;
    if (auto* sp = std::get_if<Sphere>(&mParams)) {
        s << "sphere radius " << sp->radius << " at " << vecStr(sp->center);
    } else if (auto* t = std::get_if<Torus>(&mParams)) {
        s << "torus major " << t->majorRadius << " minor " << t->minorRadius << " axis "
          << vecStr(t->axis) << " at " << vecStr(t->center);
    } else if (auto* b = std::get_if<Box>(&mParams)) {
        s << "box size " << vecStr(b->size) << " rotated " << vecStr(b->rotationDeg) << " deg at "
          << vecStr(b->center);
    } else if (auto* h = std::get_if<Tetrahedron>(&mParams)) {
        s << "tetrahedron edge " << h->edge << " rotated " << vecStr(h->rotationDeg) << " deg at "
          << vecStr(h->center);
    }
    return s.str();
}

} // namespace dmap
