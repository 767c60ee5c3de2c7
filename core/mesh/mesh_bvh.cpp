#include "core/mesh/mesh_bvh.h"

#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace dmap {
namespace {

/// Triangles per leaf: small enough that exact leaf sums are cheap, large enough
/// that the tree (about 190 bytes a node) stays well below the triangle data.
constexpr uint32_t kLeafSize = 8;
/// Subtrees with fewer triangles are built serially (task overhead beats the gain).
constexpr uint32_t kParallelBuildMin = 8192;
constexpr double kInvFourPi = 0.25 / 3.14159265358979323846;

Vec3d centroidOf(const Vec3d& a, const Vec3d& b, const Vec3d& c) { return (a + b + c) / 3.0; }

double boxDistanceSqr(const Vec3d& p, const Vec3d& lo, const Vec3d& hi) {
    double d2 = 0.0;
    for (int i = 0; i < 3; ++i) {
        const double d = p[i] < lo[i] ? lo[i] - p[i] : (p[i] > hi[i] ? p[i] - hi[i] : 0.0);
        d2 += d * d;
    }
    return d2;
}

} // namespace

double triangleWinding(const Vec3d& q, const Vec3d& A, const Vec3d& B, const Vec3d& C) {
    const Vec3d a = A - q, b = B - q, c = C - q;
    const double la = a.length(), lb = b.length(), lc = c.length();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    if (num == 0.0 && den <= 0.0) return 0.0; // q on the triangle's plane, seen edge-on
    return 2.0 * std::atan2(num, den) * kInvFourPi;
}

uint32_t TriangleBvh::nodesFor(uint32_t count) {
    if (count <= kLeafSize) return 1;
    return 1 + nodesFor(count / 2) + nodesFor(count - count / 2);
}

double TriangleBvh::estimateBytes(size_t triangles) {
    const double nodes = 2.0 * double(triangles) / kLeafSize + 1.0;
    return double(triangles) * sizeof(Tri) + nodes * sizeof(Node);
}

TriangleBvh::TriangleBvh(const std::vector<openvdb::Vec3d>& points,
                         const std::vector<openvdb::Vec3I>& triangles, bool threaded) {
    mTris.resize(triangles.size());
    for (size_t i = 0; i < triangles.size(); ++i) {
        const auto& t = triangles[i];
        mTris[i] = Tri{points[t[0]], points[t[1]], points[t[2]], uint32_t(i)};
    }
    if (mTris.empty()) return;
    mNodes.resize(nodesFor(uint32_t(mTris.size())));
    build(0, uint32_t(mTris.size()), 0, threaded);
}

uint32_t TriangleBvh::build(uint32_t first, uint32_t count, uint32_t ni, bool threaded) {
    Node& n = mNodes[ni];
    if (count <= kLeafSize) {
        n.first = first;
        n.count = count;
        n.right = 0;
        Vec3d lo(std::numeric_limits<double>::max()), hi(-std::numeric_limits<double>::max());
        double area = 0.0;
        Vec3d weighted(0.0), plain(0.0), N(0.0);
        for (uint32_t i = first; i < first + count; ++i) {
            const Tri& t = mTris[i];
            for (const Vec3d* v : {&t.a, &t.b, &t.c}) {
                lo = minComponent(lo, *v);
                hi = maxComponent(hi, *v);
            }
            const Vec3d an = 0.5 * (t.b - t.a).cross(t.c - t.a);
            const double ar = an.length();
            const Vec3d c = centroidOf(t.a, t.b, t.c);
            area += ar;
            weighted += ar * c;
            plain += c;
            N += an;
        }
        n.lo = lo;
        n.hi = hi;
        n.area = area;
        n.centre = area > 0.0 ? weighted / area : plain / double(count);
        n.normalSum = N;
        double r2 = 0.0;
        std::fill(n.moment, n.moment + 9, 0.0);
        for (uint32_t i = first; i < first + count; ++i) {
            const Tri& t = mTris[i];
            for (const Vec3d* v : {&t.a, &t.b, &t.c}) r2 = std::max(r2, (*v - n.centre).lengthSqr());
            const Vec3d an = 0.5 * (t.b - t.a).cross(t.c - t.a);
            const Vec3d d = centroidOf(t.a, t.b, t.c) - n.centre;
            for (int r = 0; r < 3; ++r)
                for (int s = 0; s < 3; ++s) n.moment[3 * r + s] += an[r] * d[s];
        }
        n.radius = std::sqrt(r2);
        return ni;
    }
    // Median split along the longest axis of the triangle centroids.
    Vec3d lo(std::numeric_limits<double>::max()), hi(-std::numeric_limits<double>::max());
    for (uint32_t i = first; i < first + count; ++i) {
        const Vec3d c = centroidOf(mTris[i].a, mTris[i].b, mTris[i].c);
        lo = minComponent(lo, c);
        hi = maxComponent(hi, c);
    }
    const Vec3d ext = hi - lo;
    const int axis = ext[0] >= ext[1] ? (ext[0] >= ext[2] ? 0 : 2) : (ext[1] >= ext[2] ? 1 : 2);
    const uint32_t half = count / 2;
    std::nth_element(mTris.begin() + first, mTris.begin() + first + half, mTris.begin() + first + count,
                     [axis](const Tri& x, const Tri& y) {
                         const double cx = x.a[axis] + x.b[axis] + x.c[axis];
                         const double cy = y.a[axis] + y.b[axis] + y.c[axis];
                         return cx < cy || (cx == cy && x.index < y.index);
                     });
    const uint32_t left = ni + 1;
    const uint32_t right = ni + 1 + nodesFor(half);
    if (threaded && count >= kParallelBuildMin) {
        tbb::parallel_invoke([&] { build(first, half, left, true); },
                             [&] { build(first + half, count - half, right, true); });
    } else {
        build(first, half, left, threaded);
        build(first + half, count - half, right, threaded);
    }
    const Node& L = mNodes[left];
    const Node& R = mNodes[right];
    n.first = first;
    n.count = count;
    n.right = right;
    n.lo = minComponent(L.lo, R.lo);
    n.hi = maxComponent(L.hi, R.hi);
    n.area = L.area + R.area;
    n.centre = n.area > 0.0 ? (L.area * L.centre + R.area * R.centre) / n.area : 0.5 * (L.centre + R.centre);
    n.normalSum = L.normalSum + R.normalSum;
    const Vec3d dL = L.centre - n.centre, dR = R.centre - n.centre;
    for (int r = 0; r < 3; ++r)
        for (int s = 0; s < 3; ++s)
            n.moment[3 * r + s] = L.moment[3 * r + s] + L.normalSum[r] * dL[s] + R.moment[3 * r + s] +
                                  R.normalSum[r] * dR[s];
    // Radius: the smaller of the child bound and the farthest box corner.
    const double childBound = std::max(dL.length() + L.radius, dR.length() + R.radius);
    double corner2 = 0.0;
    for (int k = 0; k < 8; ++k) {
        const Vec3d c(k & 1 ? n.hi[0] : n.lo[0], k & 2 ? n.hi[1] : n.lo[1], k & 4 ? n.hi[2] : n.lo[2]);
        corner2 = std::max(corner2, (c - n.centre).lengthSqr());
    }
    n.radius = std::min(childBound, std::sqrt(corner2));
    return ni;
}

BBoxd TriangleBvh::bounds() const {
    if (mNodes.empty()) return BBoxd();
    return BBoxd(mNodes[0].lo, mNodes[0].hi);
}

double TriangleBvh::distance(const Vec3d& p, uint32_t* triangle) const {
    double best2 = std::numeric_limits<double>::infinity();
    uint32_t bestTri = 0;
    if (mNodes.empty()) return best2;
    // Depth-first, nearer child first; prune by box distance.
    uint32_t stack[128];
    int sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
        const Node& n = mNodes[stack[--sp]];
        if (boxDistanceSqr(p, n.lo, n.hi) >= best2) continue;
        if (n.right == 0) {
            for (uint32_t i = n.first; i < n.first + n.count; ++i) {
                const Tri& t = mTris[i];
                const double d = pointTriangleDistance(p, t.a, t.b, t.c);
                if (d * d < best2 || (d * d == best2 && t.index < bestTri)) {
                    best2 = d * d;
                    bestTri = t.index;
                }
            }
            continue;
        }
        const uint32_t l = uint32_t(&n - mNodes.data()) + 1, r = n.right;
        const double dl = boxDistanceSqr(p, mNodes[l].lo, mNodes[l].hi);
        const double dr = boxDistanceSqr(p, mNodes[r].lo, mNodes[r].hi);
        if (dl <= dr) {
            stack[sp++] = r;
            stack[sp++] = l;
        } else {
            stack[sp++] = l;
            stack[sp++] = r;
        }
    }
    if (triangle) *triangle = bestTri;
    return std::sqrt(best2);
}

double TriangleBvh::windingNumber(const Vec3d& q, double beta) const {
    if (mNodes.empty()) return 0.0;
    double w = 0.0;
    uint32_t stack[128];
    int sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
        const uint32_t ni = stack[--sp];
        const Node& n = mNodes[ni];
        const Vec3d r = n.centre - q;
        const double d2 = r.lengthSqr();
        if (d2 > beta * beta * n.radius * n.radius) {
            // Far field: w ~ N . f(r) + sum_ij J_ij M_ij with f(r) = r / (4 pi |r|^3),
            // J = (I / |r|^3 - 3 r r^T / |r|^5) / (4 pi).
            const double d = std::sqrt(d2);
            const double inv3 = 1.0 / (d2 * d);
            const double inv5 = inv3 / d2;
            double t = n.normalSum.dot(r) * inv3;
            double trace = 0.0;
            for (int i = 0; i < 3; ++i)
                for (int j = 0; j < 3; ++j)
                    trace += ((i == j ? inv3 : 0.0) - 3.0 * r[i] * r[j] * inv5) * n.moment[3 * i + j];
            w += (t + trace) * kInvFourPi;
            continue;
        }
        if (n.right == 0) {
            for (uint32_t i = n.first; i < n.first + n.count; ++i)
                w += triangleWinding(q, mTris[i].a, mTris[i].b, mTris[i].c);
            continue;
        }
        stack[sp++] = n.right;
        stack[sp++] = ni + 1;
    }
    return w;
}

double TriangleBvh::windingNumberExact(const Vec3d& q) const {
    double w = 0.0;
    for (const Tri& t : mTris) w += triangleWinding(q, t.a, t.b, t.c);
    return w;
}

} // namespace dmap
