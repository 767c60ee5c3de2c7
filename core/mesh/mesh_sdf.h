// mesh_sdf.h: triangle meshes -> exact narrow-band level sets.
//
// Contract (implemented in core/mesh/mesh_sdf.cpp, the only translation unit that
// instantiates OpenVDB's mesh-to-volume): band voxels hold the exact distance to the
// nearest triangle in world units; the sign comes from the chosen SignMethod; grid
// conventions as core/levelset/narrowband.h (level-set class, background = halfWidth *
// voxelSize, interior at -background). `core` sees only plain arrays, never OpenMesh.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace dmap {

struct TriangleMesh {
    std::vector<openvdb::Vec3d> points;    ///< world units
    std::vector<openvdb::Vec3I> triangles; ///< indices into points
};

enum class SignMethod { Auto, Flood, Winding, Unsigned };

/// Distance engine: dmap's exact band (core/mesh/mesh_band.h, the default) or OpenVDB's
/// meshToVolume followed by a repair pass (kept for comparison, `--mesh-engine openvdb`).
enum class MeshEngine { Dmap, OpenVdb };

/// Counts over the mesh with vertices welded by exact position (so an STL-style soup
/// counts like the indexed mesh it describes). Edges are counted once; a boundary
/// edge has one triangle, a non-manifold edge more than two.
struct MeshTopology {
    uint64_t vertices = 0, triangles = 0, boundaryEdges = 0, nonmanifoldEdges = 0, components = 0;
    uint64_t degenerateTriangles = 0; ///< triangles with a repeated (welded) vertex
    uint64_t inconsistentEdges = 0;   ///< two-triangle edges both traversed the same way
    uint64_t duplicateTriangles = 0;  ///< winding sign only: repeated triangles ignored
    uint64_t flippedTriangles = 0;    ///< winding sign only: triangles re-oriented
    uint64_t rimBlocks = 0;           ///< winding sign only: 8^3 blocks near rim edges, signed voxel by voxel
};

struct MeshBandOptions {
    double voxelSize = 1.0;  ///< world units
    double halfWidth = 3.0;  ///< voxels
    SignMethod sign = SignMethod::Auto;
    MeshEngine engine = MeshEngine::Dmap;
    bool threaded = true;
};

struct MeshBandResult {
    openvdb::FloatGrid::Ptr grid;
    SignMethod signUsed = SignMethod::Flood;
    MeshTopology topology;
    std::vector<std::pair<std::string, double>> stages; ///< seconds per stage
    /// The triangles the sign used when it dropped duplicates or re-oriented patches
    /// (topology.duplicateTriangles or flippedTriangles > 0; indices into the mesh's
    /// points), else empty: the mesh's own triangles.
    std::vector<openvdb::Vec3I> signTriangles;
};

/// Builds the narrow band; throws UserError on invalid meshes (no triangles, NaN
/// coordinates, indices out of range) and ResourceError above the memory budget.
MeshBandResult meshToNarrowBand(const TriangleMesh& mesh, const MeshBandOptions& options);

const char* toString(SignMethod s);
const char* toString(MeshEngine e);

/// World-space bounding box of the vertices that triangles use.
openvdb::math::BBox<openvdb::Vec3d> meshBounds(const TriangleMesh& mesh);

/// A grid's `iso` level set rebuilt as a narrow band of halfWidth voxels at a new
/// uniform voxel size (OpenVDB's levelSetRebuild: the iso surface meshed, then its
/// distance field), for resampling a level set or turning a fog volume into one.
/// `error` gets |rebuilt - input| (in the new voxels) at the rebuilt grid's active
/// voxels where the input (trilinear, less iso) lies inside its own band.
openvdb::FloatGrid::Ptr rebuildLevelSet(const openvdb::FloatGrid& grid, double iso, double voxelSize, double halfWidthVoxels,
                                        double* maxErrorVoxels = nullptr, double* meanErrorVoxels = nullptr);

} // namespace dmap
