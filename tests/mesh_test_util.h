// mesh_test_util.h: triangle meshes for the mesh tests (test_mesh.cpp, test_mesh_band.cpp).
#pragma once

#include "core/mesh/mesh_sdf.h"
#include "core/analytic/shapes.h"

namespace dmap::test {

/// Exactly the box of core/analytic/shapes.h as 12 outward triangles.
inline TriangleMesh boxMesh(const Vec3d& centre, const Vec3d& size, const Vec3d& rotDeg) {
    const Mat3d R = rotationXYZ(rotDeg);
    TriangleMesh m;
    for (int i = 0; i < 8; ++i) {
        const Vec3d l((i & 4 ? 0.5 : -0.5) * size[0], (i & 2 ? 0.5 : -0.5) * size[1], (i & 1 ? 0.5 : -0.5) * size[2]);
        m.points.push_back(centre + R * l);
    }
    const int quads[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
    for (const auto& q : quads) {
        m.triangles.emplace_back(q[0], q[1], q[2]);
        m.triangles.emplace_back(q[0], q[2], q[3]);
    }
    return m;
}

/// Appends b's triangles to a (reversed if flip).
inline void append(TriangleMesh& a, const TriangleMesh& b, bool flip = false) {
    const uint32_t off = uint32_t(a.points.size());
    a.points.insert(a.points.end(), b.points.begin(), b.points.end());
    for (const auto& t : b.triangles)
        a.triangles.push_back(flip ? openvdb::Vec3I(t[0] + off, t[2] + off, t[1] + off)
                                   : openvdb::Vec3I(t[0] + off, t[1] + off, t[2] + off));
}

} // namespace dmap::test
