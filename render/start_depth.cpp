#include "render/start_depth.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace dmap {
namespace {

struct Footprint {
    float t;
    int x0, x1, y0, y1; ///< inclusive pixel rectangle
};

/// Rows per raster task: each task scans every footprint once.
constexpr int kRasterRows = 32;

/// Rounds a double down to a float.
float floatBelow(double v) {
    float f = float(v);
    if (double(f) > v) f = std::nextafter(f, -std::numeric_limits<float>::infinity());
    return f;
}

} // namespace

bool startDepths(const Camera& cam, size_t n, const std::function<IndexBoxD(size_t)>& boxes, const AffineMap& toWorld,
                 double margin, bool threaded, HugeVector<float>& out) {
    const int W = cam.width, H = cam.height;
    const double k = std::tan(0.5 * cam.fovDeg * M_PI / 180.0), half = 0.5 * cam.orthoWidth;
    HugeVector<Footprint> fp(n);
    // An axis-aligned index-to-world map (scales and a translation): world boxes are
    // boxes, and the eye's distance to the box bounds t more tightly than the sphere.
    bool aligned = true;
    for (int a = 0; a < 3; ++a) {
        const Vec3d& col = toWorld.axis[a];
        for (int b = 0; b < 3; ++b)
            if (b != a && std::abs(col[b]) > 1e-12 * col.length()) aligned = false;
    }
    // Footprint of box i; area 0 (x0 > x1) when no ray can meet it.
    auto project = [&](size_t i) -> double {
        const IndexBoxD b = boxes(i);
        Footprint& f = fp[i];
        f = {0.0f, 1, 0, 1, 0};
        Vec3d cw[8];
        const Vec3d base = toWorld(b.lo), ex = toWorld.axis[0] * (b.hi[0] - b.lo[0]),
                    ey = toWorld.axis[1] * (b.hi[1] - b.lo[1]), ez = toWorld.axis[2] * (b.hi[2] - b.lo[2]);
        for (int c = 0; c < 8; ++c) {
            cw[c] = base;
            if (c & 4) cw[c] += ex;
            if (c & 2) cw[c] += ey;
            if (c & 1) cw[c] += ez;
        }
        const Vec3d centre = base + (ex + ey + ez) * 0.5;
        double R = 0.0, zmin = std::numeric_limits<double>::infinity(), zmax = -zmin;
        for (const Vec3d& q : cw) {
            R = std::max(R, (q - centre).length());
            const double z = (q - cam.eye).dot(cam.forward);
            zmin = std::min(zmin, z);
            zmax = std::max(zmax, z);
        }
        if (zmax <= 0.0) return 0.0; // behind the camera: rays go forward only
        double t;
        if (cam.orthographic) {
            t = zmin; // (q - eye).forward over the box is smallest at a corner
        } else if (aligned) {
            Vec3d lo = cw[0], hi = cw[0];
            for (const Vec3d& q : cw)
                for (int a = 0; a < 3; ++a) {
                    lo[a] = std::min(lo[a], q[a]);
                    hi[a] = std::max(hi[a], q[a]);
                }
            double d2 = 0.0; // squared distance from the eye to the box
            for (int a = 0; a < 3; ++a) {
                const double g = std::max({lo[a] - cam.eye[a], 0.0, cam.eye[a] - hi[a]});
                d2 += g * g;
            }
            t = std::sqrt(d2);
        } else {
            t = (centre - cam.eye).length() - R;
        }
        f.t = floatBelow(t - margin - 1e-9 * std::abs(t));
        double x0 = 0.0, x1 = W - 1, y0 = 0.0, y1 = H - 1;
        if (cam.orthographic || zmin > 1e-9 * (1.0 + zmax)) {
            double pxMin = std::numeric_limits<double>::infinity(), pxMax = -pxMin, pyMin = pxMin, pyMax = -pxMin;
            for (const Vec3d& q : cw) {
                const Vec3d v = q - cam.eye;
                const double s = cam.orthographic ? half : v.dot(cam.forward) * k;
                const double sx = v.dot(cam.right) / s, sy = v.dot(cam.up) / s; // as in Camera::ray
                const double px = 0.5 * (sx + 1.0) * W, py = 0.5 * (H - sy * W);
                pxMin = std::min(pxMin, px);
                pxMax = std::max(pxMax, px);
                pyMin = std::min(pyMin, py);
                pyMax = std::max(pyMax, py);
            }
            x0 = std::max(x0, std::floor(pxMin) - 1.0);
            x1 = std::min(x1, std::floor(pxMax) + 1.0);
            y0 = std::max(y0, std::floor(pyMin) - 1.0);
            y1 = std::min(y1, std::floor(pyMax) + 1.0);
        } // else the box reaches behind the eye plane: every pixel
        if (!(x0 <= x1 && y0 <= y1)) return 0.0;
        f.x0 = int(x0);
        f.x1 = int(x1);
        f.y0 = int(y0);
        f.y1 = int(y1);
        return (x1 - x0 + 1.0) * (y1 - y0 + 1.0);
    };
    double work = 0.0;
    if (threaded)
        work = tbb::parallel_reduce(
            tbb::blocked_range<size_t>(0, n, 1024), 0.0,
            [&](const tbb::blocked_range<size_t>& r, double a) {
                for (size_t i = r.begin(); i != r.end(); ++i) a += project(i);
                return a;
            },
            [](double a, double b) { return a + b; });
    else
        for (size_t i = 0; i < n; ++i) work += project(i);
    if (work > kMaxStartRasterPerPixel * double(W) * double(H)) return false;

    constexpr int C = kStartRasterCell;
    const int RW = (W + C - 1) / C, RH = (H + C - 1) / C;
    out.assign(size_t(RW) * size_t(RH), std::numeric_limits<float>::infinity());
    auto fill = [&](int r0, int r1) { // raster rows [r0, r1)
        for (const Footprint& f : fp) {
            const int ya = std::max(f.y0 / C, r0), yb = std::min(f.y1 / C, r1 - 1);
            const int xa = f.x0 / C, xb = f.x1 / C;
            for (int y = ya; y <= yb; ++y) {
                float* row = &out[size_t(y) * RW];
                for (int x = xa; x <= xb; ++x) row[x] = std::min(row[x], f.t);
            }
        }
    };
    const int bands = (RH + kRasterRows - 1) / kRasterRows;
    if (threaded)
        tbb::parallel_for(tbb::blocked_range<int>(0, bands, 1), [&](const tbb::blocked_range<int>& r) {
            for (int b = r.begin(); b != r.end(); ++b) fill(b * kRasterRows, std::min(RH, (b + 1) * kRasterRows));
        });
    else
        fill(0, RH);
    return true;
}

} // namespace dmap
