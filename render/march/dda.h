// render/march/dda.h: the 3D DDA (Amanatides and Woo) that walks a ray through a
// lattice of cubes, one template for every level of the march: cells (Dim 1) and
// lower-node slots (Dim 8). NanoVDB's nanovdb/util/HDDA.h has the same idea.
#pragma once

#include "render/march/basics.h"

#include <nanovdb/NanoVDB.h>

namespace dmap::detail {

/// The axis of the smallest of three face parameters, as if/else would pick it
/// (ties: 1 over 0, 2 over both), by selects: which axis a DDA crosses next is
/// not predictable. tMin: that parameter.
inline int nearestFace(double t0, double t1, double t2, double& tMin) {
    const int a01 = !(t0 < t1);
    const double m01 = a01 ? t1 : t0;
    const bool z = !(m01 < t2);
    tMin = z ? t2 : m01;
    return z ? 2 : a01;
}

/// A ray o + t d walking cubes Dim voxels wide, cube `cell` (lattice units) at a
/// time: tMax[a] is where it leaves the cube through its face on axis a (+inf if
/// d[a] is 0). Every member is indexed by a constant (advance() dispatches on the
/// axis), so a DDA local to a loop lives in registers.
/// The face parameter is (base[a] + double(Dim * cell[a] + up[a])) * inv[a]:
/// startAt() keeps the whole integer face coordinate exact (base -o), startIn() a
/// node-local one with the node origin folded into base. Each level keeps the
/// rounding it has always had: either form gives other bits of t than the other.
template <int Dim>
struct Dda {
    int cell[3];
    int step[3]; ///< -1, 0 or +1 per axis
    double tMax[3];

    /// At cell c of the global lattice (Dim 1): faces from the exact integer plane.
    void startAt(const nanovdb::Coord& c, const Vec3d& o, const Vec3d& d, const InvDir& id) {
        static_assert(Dim == 1, "global lattice coordinates are cells");
        for (int a = 0; a < 3; ++a) {
            step[a] = int(d[a] > 0.0) - int(d[a] < 0.0);
            base[a] = -o[a];
            up[a] = step[a] > 0;
            inv[a] = id.inv[a];
            cell[a] = c[a];
            tMax[a] = step[a] ? face(a) : kInf;
        }
    }

    /// In the node of N^3 cubes at org, at the cube holding p (clamped into the node).
    template <int N>
    void startIn(const nanovdb::Coord& org, const Vec3d& p, const Vec3d& o, const Vec3d& d, const InvDir& id) {
        for (int a = 0; a < 3; ++a) {
            step[a] = int(d[a] > 0.0) - int(d[a] < 0.0);
            base[a] = org[a] + Dim * (step[a] > 0) - o[a];
            up[a] = 0;
            inv[a] = id.inv[a];
        }
        locate<N>(org, p);
    }

    /// Moves to the cube holding p (clamped into the N^3 node at org), as startIn().
    template <int N>
    void locate(const nanovdb::Coord& org, const Vec3d& p) {
        for (int a = 0; a < 3; ++a) {
            cell[a] = std::max(0, std::min(N - 1, ifloor((p[a] - org[a]) * (1.0 / Dim))));
            tMax[a] = step[a] ? face(a) : kInf;
        }
    }

    /// The axis whose face the ray crosses first, and there (tFace).
    int nextAxis(double& tFace) const { return nearestFace(tMax[0], tMax[1], tMax[2], tFace); }

    /// Into the neighbour across the face on axis a; returns the new cell[a].
    int advance(int a) {
        if (a == 0) return advanceOn<0>();
        if (a == 1) return advanceOn<1>();
        return advanceOn<2>();
    }

    /// Sets cell[a] to v (a cube of the same node), its face parameter with it.
    void setCell(int a, int v) {
        if (a == 0) setOn<0>(v);
        else if (a == 1) setOn<1>(v);
        else setOn<2>(v);
    }

    /// step[a] for a run-time axis, without indexing by it.
    int stepOn(int a) const { return a == 0 ? step[0] : (a == 1 ? step[1] : step[2]); }

private:
    static constexpr double kInf = std::numeric_limits<double>::infinity();
    double base[3], inv[3];
    int up[3];

    double face(int a) const { return (base[a] + double(Dim * cell[a] + up[a])) * inv[a]; }
    template <int A>
    int advanceOn() {
        cell[A] += step[A];
        tMax[A] = face(A);
        return cell[A];
    }
    template <int A>
    void setOn(int v) {
        cell[A] = v;
        tMax[A] = step[A] ? face(A) : kInf;
    }
};

} // namespace dmap::detail
