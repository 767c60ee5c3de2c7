// mesh_bvh.h: a bounding-volume hierarchy over a triangle soup, for exact
// point-to-mesh distances and the generalized winding number.
//
// - distance(): exact Euclidean distance (world units) from a point to the nearest
//   triangle, by branch and bound over the boxes; independent of OpenVDB's
//   mesh-to-volume, so the convert report can check that engine against it.
// - windingNumber(): the generalized winding number w(q) = sum of the triangles'
//   signed solid angles / 4 pi (Jacobson et al. 2013), with the hierarchical
//   far-field approximation of Barill et al. 2018 ("Fast winding numbers for soups
//   and clouds"): a node whose expansion centre is farther than beta times its
//   radius from q contributes its first-order (dipole + gradient) Taylor term; nearer
//   nodes are opened and leaves are summed exactly. w = 1 inside a closed, outward
//   oriented surface, 0 outside, and varies smoothly across holes.
// - windingNumberExact(): the same sum over every triangle, no approximation (O(n)).
// Building is O(n log n); queries are const and safe to run from many threads.
#pragma once

#include "core/analytic/shapes.h"
#include "core/base/huge_pages.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace dmap {

/// Default opening ratio: a node is treated as far when |q - centre| > beta * radius.
/// Barill et al. use 2; with the first-order term the error is ~1e-3 in w, far below
/// what moves the inside test (w > 1/2) except right at a hole's virtual surface.
constexpr double kWindingBeta = 2.0;

class TriangleBvh {
public:
    /// Triangles with an index out of range are the caller's error (validate first).
    TriangleBvh(const std::vector<openvdb::Vec3d>& points, const std::vector<openvdb::Vec3I>& triangles,
                bool threaded = true);

    /// Exact unsigned distance from p to the nearest triangle (world units); also the
    /// index of that triangle in the input order. +infinity for an empty soup.
    double distance(const Vec3d& p, uint32_t* triangle = nullptr) const;

    /// Hierarchical generalized winding number at q (see the file comment).
    double windingNumber(const Vec3d& q, double beta = kWindingBeta) const;

    /// Exact generalized winding number at q: the sum over all triangles.
    double windingNumberExact(const Vec3d& q) const;

    size_t triangleCount() const { return mTris.size(); }
    size_t nodeCount() const { return mNodes.size(); }
    BBoxd bounds() const;
    /// Bytes a BVH over n triangles takes (for memory estimates before building).
    static double estimateBytes(size_t triangles);

private:
    struct Tri {
        Vec3d a, b, c;
        uint32_t index; // position in the input
    };
    struct Node {
        Vec3d lo, hi;     // box
        Vec3d centre;     // area-weighted centroid (expansion centre)
        Vec3d normalSum;  // sum of area * unit normal = sum of cross / 2
        double area;      // total triangle area
        double radius;    // max distance from centre to any vertex below
        double moment[9]; // sum of (area * n) (c_t - centre)^T, row-major
        uint32_t first, count; // leaf: triangles [first, first + count)
        uint32_t right;        // internal: right child (left child is this + 1)
    };
    uint32_t build(uint32_t first, uint32_t count, uint32_t nodeIndex, bool threaded);
    static uint32_t nodesFor(uint32_t count);

    HugeVector<Tri> mTris;
    HugeVector<Node> mNodes;
};

/// Signed solid angle of triangle (a, b, c) seen from q, divided by 4 pi
/// (van Oosterom and Strackee 1983); positive when q is behind the triangle
/// (on the side opposite to (b - a) x (c - a)).
double triangleWinding(const Vec3d& q, const Vec3d& a, const Vec3d& b, const Vec3d& c);

} // namespace dmap
