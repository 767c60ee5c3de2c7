// build.h: scene objects -> distance grids in memory (used by convert and render).
//
// One entry point dispatches on the object's source: analytic shapes are sampled
// exactly (core/levelset/narrowband.h), meshes go through build_mesh.cpp, masks through
// build_mask.cpp, and vdb sources are read from their file. Command-line
// overrides (voxel size, resolution, half-width, encoding) win over the scene.
#pragma once

#include "cli/build_options.h"
#include "vdbio/scene_file.h"

#include "core/analytic/shapes.h"
#include "core/grid/nano_handle.h"
#include "core/levelset/error_metrics.h"
#include "render/renderer.h"

#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>

#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace dmap {

struct BuiltObject {
    std::string name;
    openvdb::FloatGrid::Ptr grid; ///< null when built straight into `nano`
    /// Analytic sources with BuildOptions::nanoOutput: the NanoVDB grid in its
    /// encoding, and storedError its values' error against the exact distance.
    std::optional<NanoHandle> nano;
    std::optional<ErrorStats> storedError;
    double voxelSize = 1.0;
    double halfWidth = 3.0;
    Encoding encoding = Encoding::Float;
    std::string sourceDescription;       ///< dmap:source metadata
    std::optional<AnalyticSdf> exact;    ///< analytic sources: the exact distance
    /// Masks and grid files: the analytic shape the surface approximates (a scene's
    /// "reference" or the file's dmap:reference metadata), for errors; not the stored distance.
    std::optional<AnalyticSdf> reference;
    std::vector<std::string> warnings;
    nlohmann::json extra = nlohmann::json::object(); ///< "mesh" / "mask" report blocks, "error" if measured
    std::vector<std::pair<std::string, double>> stages; ///< seconds per stage
    /// The source's "error" block measured on the values an encoding stores
    /// (meshes: the independent BVH again), or empty: no such reference.
    std::function<nlohmann::json(const openvdb::FloatGrid&)> measureStored;
    double seconds = 0.0;
};

/// Told of every build stage as it ends (object name, stage, seconds): the
/// progress of convert and render in logs. Empty (the default): silent.
using StageListener = std::function<void(const std::string&, const std::string&, double)>;
void setStageListener(StageListener listener);

/// Appends the stage to b.stages and tells the listener.
void addStage(BuiltObject& b, const std::string& stage, double seconds);

/// Builds the grid(s) of one scene object (a mask with several labels gives one
/// grid per label). Throws UserError on bad input.
std::vector<BuiltObject> buildObject(const SceneObject& object, const BuildOptions& options);

/// Resolves the voxel size of an object: options.voxelSize, else
/// options.resolution over the longest side of `bounds`, else the object's own.
/// Converts a built object (FloatGrid) to a render object: NanoVDB in the object's
/// encoding (half storage renders as float), the normal field if the object asks.
RenderObject prepareObject(const BuiltObject& built, const SceneObject& spec);

double resolveVoxelSize(const SceneObject& object, const BuildOptions& options, const BBoxd& bounds);

// Source-specific builders (build_mesh.cpp, build_mask.cpp).
std::vector<BuiltObject> buildMeshObject(const SceneObject& object, const MeshSource& source,
                                         const BuildOptions& options);
std::vector<BuiltObject> buildMaskObject(const SceneObject& object, const MaskSource& source,
                                         const BuildOptions& options);

} // namespace dmap
