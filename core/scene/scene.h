// scene.h: the in-memory scene description: objects and their sources,
// materials, normal estimators, camera, lights and image. Plain data with the
// defaults of docs/scene-format.md; vdbio/scene_file.h parses it from JSON.
#pragma once

#include "core/analytic/shapes.h"
#include "core/grid/encoding.h"

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace dmap {

struct MeshSource {
    std::filesystem::path path;
    std::string sign = "auto"; ///< auto | flood | winding | unsigned
    std::string engine = "dmap"; ///< dmap (exact band) | openvdb (meshToVolume + repair)
    /// "y": the file's axes as they are (OBJ's Y-up). "z": rotated +90 degrees about X,
    /// (x, y, z) -> (x, -z, y), as Blender's OBJ importer turns a Y-up file Z-up.
    std::string upAxis = "y";
};

/// The mask methods a user can name (`--method`, a scene's mask `method`; docs/masks.md).
inline const std::vector<std::string>& maskMethods() {
    static const std::vector<std::string> m{"auto", "cesn", "cesn-paper", "naive", "crossings", "gaussian", "edt"};
    return m;
}
/// "auto, cesn, ..." for messages.
inline std::string maskMethodList() {
    std::string s;
    for (const auto& m : maskMethods()) s += (s.empty() ? "" : ", ") + m;
    return s;
}

struct MaskSource {
    std::filesystem::path path;
    std::vector<int> labels;          ///< empty: every voxel > 0 (or threshold)
    bool allLabels = false;           ///< "labels": "all"
    std::optional<double> threshold;  ///< grey data: inside where value >= threshold
    std::string method = "cesn";      ///< one of maskMethods()
    int iterations = -1;              ///< -1: method default
    // Raw volumes only (command line --dims/--spacing/--type):
    std::array<int, 3> rawDims{0, 0, 0};
    Vec3d rawSpacing{1.0};
    std::string rawType = "u8";       ///< u8 | u16 | f32
    /// The analytic shape the mask was voxelised from, if known: the report then
    /// measures the net and the grid against its exact surface, render its normals.
    std::optional<ShapeParams> reference;
};

struct VdbSource {
    std::filesystem::path path;
    std::string grid; ///< empty: the first level-set grid
    /// The analytic shape the grid approximates (else the file's dmap:reference
    /// metadata, if any): render errors are measured against it.
    std::optional<ShapeParams> reference;
    /// A grid file given as the input itself: every float level-set grid becomes an
    /// object named as its grid (or those `grids` names); `iso` turns fog volumes'
    /// iso surfaces into level sets too.
    bool everyGrid = false;
    std::vector<std::string> grids;
    std::optional<double> iso;
};

using ObjectSource = std::variant<Sphere, Torus, Box, Tetrahedron, MeshSource, MaskSource, VdbSource>;

/// The analytic shape of a source, if it is one.
std::optional<ShapeParams> analyticShape(const ObjectSource& source);

struct Material {
    Vec3d color{0.9, 0.8, 0.7};
    double opacity = 1.0;
    double ambient = 0.1;
    double diffuse = 0.7;
    double specular = 0.4;
    double shininess = 40.0;
};

/// Normal estimator: the paper's distance-map central difference, the binary
/// mask's central difference, or the binary mask smoothed by a Gaussian of
/// support gaussianSize (7, 13 or 19 voxels) then central differences.
struct NormalsSpec {
    enum class Kind { Distance, Binary, Gaussian };
    Kind kind = Kind::Distance;
    int gaussianSize = 0;
};

/// How keyframed values move between keys. Before the first key and after the
/// last, the end key's value holds.
enum class Interpolation { Linear, CatmullRom };

/// The frames a scene's animation spans: start, start + step, ... <= end.
struct FrameRange {
    int start = 1;
    int end = 1;
    int step = 1;
};

/// Rigid motion keys of one object: the object at rest turned by rotationDeg
/// (about x, then y, then z) about `pivot`, then moved by `translate`. A key
/// that omits a value keeps the previous key's (the first key's: zero).
struct MotionKey {
    int frame = 1;
    std::optional<Vec3d> translate;
    std::optional<Vec3d> rotationDeg;
};

struct ObjectMotion {
    std::vector<MotionKey> keys; ///< frames strictly increasing; empty: the object does not move
    Interpolation interpolation = Interpolation::Linear;
    std::optional<Vec3d> pivot;  ///< world units; default: the centre of the object's bounding box at rest
};

struct SceneObject {
    std::string name = "surface";
    ObjectSource source = Sphere{};
    double voxelSize = 1.0;       ///< world units
    bool voxelSizeSet = false;    ///< given in the file (else command line or default)
    double halfWidth = 3.0;       ///< voxels
    bool halfWidthSet = false;
    Encoding encoding = Encoding::Float;
    bool encodingSet = false;
    Material material;
    NormalsSpec normals;
    ObjectMotion motion;
};

/// A camera circling `center`: at frame f its angle about `axis` is startDeg +
/// degrees * (f - start) / (end - start + 1) of the scene's frames, raised by
/// elevationDeg towards the axis; it looks at the centre with the axis up.
/// Angle 0 lies towards +z (towards +x when the axis is nearly z); angles turn
/// counter-clockwise seen from the axis' tip.
struct CameraOrbit {
    Vec3d center{0.0};
    Vec3d axis{0.0, 1.0, 0.0};
    double radius = 1.0;       ///< world units, > 0
    double elevationDeg = 0.0; ///< (-90, 90)
    double startDeg = 0.0;
    double degrees = 360.0;
};

/// One camera key; a value it omits keeps the previous key's (the first key's:
/// the camera's own).
struct CameraKey {
    int frame = 1;
    std::optional<Vec3d> eye, lookAt, up;
    std::optional<double> fovDeg;
};

struct CameraSpec {
    bool orthographic = false;
    std::optional<Vec3d> eye;
    std::optional<Vec3d> lookAt;
    Vec3d up{0.0, 1.0, 0.0};
    double fovDeg = 30.0;         ///< horizontal, perspective
    std::optional<double> width;  ///< orthographic horizontal extent, world units
    /// Animation: at most one of orbit and keys.
    std::optional<CameraOrbit> orbit;
    std::vector<CameraKey> keys;  ///< frames strictly increasing
    Interpolation interpolation = Interpolation::Linear;
    bool animated() const { return orbit || !keys.empty(); }
};

/// A directional light: `direction` is the way the light travels (towards the scene).
struct LightSpec {
    Vec3d direction{-1.0, -1.0, -1.0};
    Vec3d color{1.0};
};

struct ImageSpec {
    int width = 512;
    int height = 512;
    int samples = 1;
    std::array<double, 4> background{0.0, 0.0, 0.0, 0.0};
};

struct Scene {
    std::filesystem::path file;  ///< the scene file ("" when parsed from text)
    std::vector<SceneObject> objects;
    std::optional<CameraSpec> camera;
    std::vector<LightSpec> lights; ///< empty: the renderer's two default lights
    ImageSpec image;
    std::optional<FrameRange> frames; ///< the animation's frames; none: one still frame
};

} // namespace dmap
