// surface_nets.h: binary masks -> constrained elastic surface nets -> closed triangle meshes
// (the paper's section 5.1, Gibson 1998, with a relaxation that does not shrink).
//
// Geometry. Voxel (i, j, k) of a BinaryMask is a sample at the local position
// ((i + offset) * spacing) in world units (anisotropic spacing allowed); voxels beyond
// the mask's dims are outside, so a mask touching its border still gives a closed surface.
// A surface cube is a 2x2x2 cell of voxel centres with mixed values. Each cube gets one
// node per sheet of surface passing through it: the inside corners of the cube are split
// into components connected along cube edges (foreground 6-connected, background
// 26-connected), so the ordinary cubes have exactly one node, as in the paper, and only
// the ambiguous configurations (e.g. two diagonally opposite inside corners) have 2-4.
// Nodes are linked when their cubes share a face that is crossed by their sheet (the
// mixed faces of the paper); these links are the edges of the quad mesh, one quad per
// mixed voxel edge.
//
// Guarantees:
// - every node stays inside its own cube less kCubeMargin of each edge, in world units;
// - the triangulation is closed, edge-manifold (every edge in exactly two triangles, in
//   opposite directions) and outward-oriented, for all 256 cube configurations;
// - the surface separates the voxel centres exactly as the mask does: each mixed voxel
//   edge is crossed an odd number of times, every other voxel edge never, and no voxel
//   centre lies on the surface (a one-voxel plate, crack or tube keeps its centres on
//   their side); see docs/masks.md for the argument;
// - relaxation is deterministic: 1 and N threads give bit-identical nodes.
#pragma once

#include "core/mesh/mesh_sdf.h"
#include "core/analytic/shapes.h"
#include "core/base/huge_pages.h"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace dmap {

/// Fraction of a cube's edge kept free at each face: nodes stay strictly inside their
/// cube, so the surface never touches a voxel centre or a cube face; 1 % of an edge
/// is far above float rounding and far below the accuracy that matters (0.1 voxel).
constexpr double kCubeMargin = 0.01;

/// A binary mask on a lattice of voxel centres (x fastest).
struct BinaryMask {
    std::array<int, 3> dims{0, 0, 0};
    std::array<int, 3> offset{0, 0, 0}; ///< lattice index of voxel (0,0,0) (crops keep their place)
    Vec3d spacing{1.0};                 ///< world units between voxel centres, per axis
    HugeVector<uint8_t> inside;         ///< 1 inside, 0 outside; size dims product

    size_t index(int i, int j, int k) const { return (size_t(k) * dims[1] + j) * dims[0] + i; }
    /// 0 beyond the dims.
    uint8_t at(int i, int j, int k) const {
        if (i < 0 || j < 0 || k < 0 || i >= dims[0] || j >= dims[1] || k >= dims[2]) return 0;
        return inside[index(i, j, k)];
    }
    /// Local position of voxel (i, j, k) (may lie beyond the dims), world units.
    Vec3d position(double i, double j, double k) const {
        return Vec3d((i + offset[0]) * spacing[0], (j + offset[1]) * spacing[1], (k + offset[2]) * spacing[2]);
    }
    uint64_t countInside() const;
};

enum class NetMethod {
    Naive,     ///< nodes at cube centres, no relaxation
    Crossings, ///< node at the mean of its mixed edges' midpoints (the binary 0.5-crossings)
    Paper,     ///< the paper: move each node to the midpoint of its links, to an energy tolerance
    Cesn       ///< ours: constrained bi-Laplacian (curvature-preserving) relaxation, see relaxNet
};
const char* toString(NetMethod m);

struct SurfaceNet {
    struct Quad {
        std::array<uint32_t, 4> nodes; ///< counter-clockwise seen from outside (outward normal)
        std::array<int, 3> voxel;      ///< the inside voxel of the mixed edge
        uint8_t dir;                   ///< 0..5: -x, +x, -y, +y, -z, +z (towards the outside voxel)
    };
    HugeVector<Vec3d> nodes;                 ///< local positions, world units
    HugeVector<std::array<int, 3>> cube;     ///< min-corner voxel of each node's cube
    HugeVector<uint32_t> linkStart, links;   ///< CSR: links of node n are links[linkStart[n] .. linkStart[n+1])
    HugeVector<Quad> quads;
    HugeVector<uint8_t> parity;              ///< (cube x+y+z) & 1: linked nodes always differ
    uint64_t ambiguousCubes = 0;             ///< cubes with more than one node
    uint64_t checkerboardFaces = 0;          ///< faces with two diagonal inside corners (seen by quads)
};

/// Builds the net with nodes at cube centres. Throws UserError if the mask has no inside
/// voxel, ResourceError above the memory budget.
SurfaceNet buildSurfaceNet(const BinaryMask& mask, bool threaded = true);

/// Moves the nodes to the mean of their cube's mixed-edge crossings of `field` at `iso`
/// (field is sampled at voxel centres like the mask, values beyond the dims are `outside`).
/// With field = the mask itself and iso 0.5 these are the binary 0.5-crossings (edge midpoints).
void placeNodesAtCrossings(SurfaceNet& net, const BinaryMask& mask, const std::vector<float>& field,
                           float iso, float outside, bool threaded = true);

struct RelaxOptions {
    NetMethod method = NetMethod::Cesn;
    int maxIterations = -1; ///< -1: the method's default budget (kPaperMaxIterations, kCesnMaxIterations)
    bool threaded = true;
};

struct RelaxResult {
    int iterations = 0;
    bool converged = true;       ///< false: the iteration budget stopped it
    double energyInitial = 0.0;  ///< world units squared
    double energyFinal = 0.0;
    std::vector<double> energies; ///< after each iteration
    std::string energyName;       ///< which energy (membrane / bending)
};

/// Default iteration budgets and stopping tolerances (relative energy change per iteration).
constexpr int kPaperMaxIterations = 2000;
constexpr int kCesnMaxIterations = 500;

/// Relaxes the net in place (Naive/Crossings: no-op apart from the energy).
RelaxResult relaxNet(SurfaceNet& net, const BinaryMask& mask, const RelaxOptions& options);

struct NetMeshStats {
    uint64_t arcVertices = 0, centroidVertices = 0;
};

/// Triangulates the net (local positions): each quad is split along its shorter
/// diagonal; quads crossing a checkerboard face get an extra vertex on that face per
/// sheet and are fanned from their centroid, which keeps the mesh edge-manifold.
TriangleMesh triangulateNet(const SurfaceNet& net, const BinaryMask& mask, NetMeshStats* stats = nullptr);

/// Membrane energy: sum over links of the squared link length (world units squared).
double membraneEnergy(const SurfaceNet& net);

} // namespace dmap
