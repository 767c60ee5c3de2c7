// renderer.h: ray-cast distance maps (NanoVDB float, Fp16 or Fp8 level sets).
//
// For every pixel the marcher (march.h) walks each object's grid in index space:
// it leaps over inactive tiles and nodes, steps by the stored distance inside the
// band (a true distance: the step never passes a zero of the trilinear field),
// tests the 8 corner signs of each cell before any trilinear sample, and solves
// the first zero of the trilinear field along the ray inside a cell to better
// than kRootToleranceVoxels. Shading is Phong (ambient + diffuse + specular) with
// directional lights; the normal is the paper's Equation 1 (6-point central
// difference of trilinear distances one voxel apart) or the object's chosen
// estimator (normal_field.h). Hits whose gradient magnitude departs from 1 by more
// than kIrregularGradientTolerance are flagged irregular and, for distance
// normals, re-estimated along the direction the field grows fastest (see
// docs/rendering.md).
// Transparent objects composite front to back until the accumulated opacity
// reaches RenderSettings::opacityCutoff. Every pixel is computed independently
// and statistics are merged in tile order, so 1 and N threads give bit-identical
// images and reports.
#pragma once

#include "render/camera.h"
#include "render/normal_field.h"

#include "core/grid/lazy_leaves.h"
#include "core/grid/nano_handle.h"
#include "core/analytic/shapes.h"
#include "core/scene/animation.h"
#include "core/scene/scene.h"

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace dmap {

/// Gradient magnitudes (voxel per voxel) further than this from 1 flag a hit as
/// irregular. No hit on a sphere of radius 3 voxels exceeds it (tested); a face
/// point a voxels from a cube edge has |g| = sqrt(2 + 2a^2) / 2, 0.71 at the edge.
constexpr double kIrregularGradientTolerance = 0.1;
/// The fallback of an irregular hit (docs/rendering.md) probes the field this far
/// (voxels) along each candidate normal: a distance grows by at most that much, and
/// by exactly that much along the true normal.
constexpr double kFallbackProbeVoxels = 2.0;
/// A candidate replaces the central difference only if the field grows this much
/// more (voxels) along it: small spheres (radius 1.5-2 voxels), whose central
/// differences are flagged too, keep them (measured: 0.02 made them worse, 0.05
/// left the cube's edges at 5.1 degrees).
constexpr double kFallbackGrowthMargin = 0.0475;
/// Half-width (voxels) the distance normal needs: its 6-point stencil reaches 1 voxel
/// either side of a hit and interpolates voxels up to 2 voxels from the surface.
constexpr double kNormalStencilHalfWidth = 2.0;
/// The trilinear zero crossing is refined until the bracket is this small (voxels).
constexpr double kRootToleranceVoxels = 1e-6;

/// One object ready to render: its NanoVDB grid plus how to shade it.
struct RenderObject {
    std::string name;
    NanoHandle handle;               ///< owns the grid (float, Fp16 or Fp8)
    Encoding encoding = Encoding::Float;
    double voxelSize = 1.0;          ///< world units
    Material material;
    NormalsSpec normals;
    std::optional<AnalyticSdf> exact; ///< analytic sources: errors are measured against it
    std::shared_ptr<const NormalField> normalField; ///< binary / gaussian estimators only
    /// The grid's leaves, decoded as rays reach them (float grids from dmap's
    /// direct .vdb reader; core/lazy_leaves.h), or null: the grid is complete.
    std::shared_ptr<LazyLeaves> lazyLeaves;
    /// Where the object is this frame (setMotion): world = motion * (the grid's map
    /// at rest). restMap holds that map once the object has moved.
    RigidMotion motion;
    std::optional<nanovdb::Map> restMap;
};

/// Moves object o rigidly to `motion` from its rest pose: the grid's
/// index-to-world map becomes motion * (the map at rest), so rays reach the grid
/// through the moved map and no voxel is resampled. The grid's world box
/// follows; analytic errors are measured in the rest frame.
void setMotion(RenderObject& o, const RigidMotion& motion);

/// Wraps a NanoVDB grid read from a file (no copy of the grid). lazy: its leaves
/// decode on first use (the direct .vdb reader's); decoded at once if the object's
/// normal estimator reads the whole grid.
RenderObject prepareObject(NanoHandle handle, const SceneObject& spec, std::shared_ptr<LazyLeaves> lazy = nullptr);

struct Light {
    Vec3d direction{-1.0, -1.0, -1.0}; ///< the way the light travels, unit length
    Vec3d color{1.0};
};

/// The two default lights, fixed to the camera: a key light from above-left of the
/// camera and a weaker fill from the right, so whatever the camera frames is lit.
std::vector<Light> defaultLights(const Camera& camera);

struct AovFlags {
    bool depth = false, normal = false, error = false, irregular = false;
};

/// Lines of one band of tiles (RenderSettings::halfBands): the tile size.
constexpr int kRenderBandLines = 16;

struct RenderSettings {
    int samples = 1;                       ///< per pixel, stratified
    std::array<double, 4> background{0.0, 0.0, 0.0, 0.0}; ///< premultiplied RGBA
    std::vector<Light> lights;             ///< empty: defaultLights(camera)
    AovFlags aov;
    bool irregularFallback = true;         ///< re-estimate irregular distance normals
    double opacityCutoff = 0.99;           ///< early ray termination
    bool threaded = true;
    bool startRaster = true;               ///< start-depth prepass (start_depth.h); false: march from the grid's box
    bool oneObjectPath = true;             ///< a scene of one opaque object skips the compositing loop (same image)
    /// RGBA stored as half bits (RenderImage::rgbaHalf, rounded as the EXR writer
    /// rounds) instead of float: half the fresh memory when the output is half.
    bool halfRgba = false;
    /// With halfRgba: each band of kRenderBandLines lines (fewer at the bottom) is
    /// handed over as soon as its tiles are done, as half RGBA bits (width * lines
    /// * 4, row-major) valid during the call, instead of being kept in
    /// RenderImage::rgbaHalf, which stays empty: no whole-image buffer. Called from
    /// worker threads, concurrently for distinct bands. Arguments: first line,
    /// line count, the bits.
    std::function<void(int, int, const uint16_t*)> halfBands;
    std::function<void(double)> progress;  ///< fraction done, called from worker threads (serialised)
};

/// std::allocator whose value-initialisation is default-initialisation: resize()
/// leaves floats unwritten, so render()'s tiles are the first to touch an image's
/// fresh pages, in parallel, rather than the main thread zeroing them all first.
template <class T>
struct UninitAllocator : std::allocator<T> {
    template <class U>
    struct rebind {
        using other = UninitAllocator<U>;
    };
    UninitAllocator() = default;
    template <class U>
    UninitAllocator(const UninitAllocator<U>&) noexcept {}
    template <class U>
    void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... A>
    void construct(U* p, A&&... a) {
        ::new (static_cast<void*>(p)) U(std::forward<A>(a)...);
    }
};
using ImageBuffer = std::vector<float, UninitAllocator<float>>;

/// Float images, row-major, row 0 at the top. rgba is premultiplied linear RGBA.
/// render() writes every value of the buffers it sizes.
struct RenderImage {
    int width = 0, height = 0;
    ImageBuffer rgba;                      ///< 4 per pixel (empty with RenderSettings::halfRgba)
    std::vector<uint16_t, UninitAllocator<uint16_t>> rgbaHalf; ///< 4 per pixel with halfRgba: half bits
    ImageBuffer depth;                     ///< world distance of the first hit (aov), 0 on a miss
    ImageBuffer normal;                    ///< 3 per pixel, world unit normal of the first hit (aov)
    ImageBuffer error;                     ///< degrees against the exact normal (aov), 0 if unknown
    ImageBuffer irregular;                 ///< 1 where the first hit was flagged (aov)
};

struct ErrorSummary {
    double mean = 0.0, p95 = 0.0, max = 0.0;
};

struct ObjectStats {
    std::string name;
    long long hits = 0;                    ///< shaded surface crossings (all layers)
    long long irregular = 0;
    bool analytic = false;
    ErrorSummary normalErrorDeg;           ///< analytic only
    double hitErrorMeanVoxels = 0.0, hitErrorMaxVoxels = 0.0; ///< analytic only
};

/// What one render() built and ran, for the report's built/skipped lists.
struct RenderWork {
    bool compositingLoop = false; ///< the general front-to-back loop (else the one-opaque-object path)
    bool generalPixelLoop = false; ///< the pixel loop with AOVs, samples, normal fields (else the plain one)
    int startRasters = 0;         ///< objects given a start-depth raster
    bool rgbaImage = false;       ///< a whole-image RGBA buffer (else bands handed over as they finish)
};

struct RenderStats {
    double seconds = 0.0;                  ///< tracing and shading only
    long long rays = 0;                    ///< primary rays
    std::vector<ObjectStats> objects;
    RenderWork work;
};

struct RenderResult {
    RenderImage image;
    RenderStats stats;
};

/// What render() prepares once per object: the marcher's acceleration
/// structures. The first render() given a cache fills it; later ones with the
/// same objects reuse it (a batch's frames). The objects' grids must not change,
/// their maps may (setMotion).
class RenderCache {
public:
    RenderCache();
    ~RenderCache();
    RenderCache(const RenderCache&) = delete;
    RenderCache& operator=(const RenderCache&) = delete;
    struct Impl;
    std::unique_ptr<Impl> impl;
};

/// Renders the objects. Throws ResourceError when the image buffers would not fit.
RenderResult render(const std::vector<RenderObject>& objects, const Camera& camera,
                    const RenderSettings& settings, RenderCache* cache = nullptr);

/// Traces the centre of pixel (x, y) serially, printing every march step, hit and
/// shading term to `log`. Returns the pixel's premultiplied RGBA.
std::array<float, 4> debugPixel(const std::vector<RenderObject>& objects, const Camera& camera,
                                const RenderSettings& settings, int x, int y, std::ostream& log);

/// World bounding box of the objects' active voxels (empty box if none).
BBoxd sceneBounds(const std::vector<RenderObject>& objects);

} // namespace dmap
