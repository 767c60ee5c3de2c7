#include "render/renderer.h"

#include "render/growth_search.h"

#include "core/grid/nanovdb_layout.h"

#include "render/march.h"
#include "render/start_depth.h"

#include "core/base/errors.h"
#include "core/base/half.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>

namespace dmap {
namespace {

using Clock = std::chrono::steady_clock;

/// Pixels per tile side: coherent rays share accessor caches; <= 32 per the style guide.
constexpr int kTileSize = kRenderBandLines;
/// After a transparent hit the object's march restarts this far past it (voxels):
/// beyond the root bracket (kRootToleranceVoxels), well inside one cell.
constexpr double kRestartVoxels = 1e-4;
/// Bound on composited layers per ray (each transparent crossing is one).
constexpr int kMaxLayers = 64;
/// Rays of a tile row marched together when one opaque object is traced with one
/// sample (Marcher::marchN): their distance steps interleave.
constexpr int kRaysInFlight = 4;
/// Subtracted from every start depth (voxels): float rounding, far below a cell.
constexpr double kStartMarginVoxels = 0.01;

/// The marcher of one object with its grid type erased; one per object per task.
struct Tracer {
    virtual ~Tracer() = default;
    /// World ray -> index ray (o, d) and its [t0, t1] inside the grid's box; false on a miss.
    virtual bool clip(const Ray& ray, Vec3d& o, Vec3d& d, double& t0, double& t1) const = 0;
    /// Marcher::march; the StreamTrace one for --debug-pixel only.
    virtual bool march(const Vec3d& o, const Vec3d& d, double t0, double t1, int sign, detail::MarchHit& hit,
                       detail::NoTrace trace) const = 0;
    virtual bool march(const Vec3d& o, const Vec3d& d, double t0, double t1, int sign, detail::MarchHit& hit,
                       detail::StreamTrace trace) const = 0;
    virtual void stencil(const Vec3d& p, double& f0, double fm[3], double fp[3]) const = 0;
    /// The trilinear field (voxels) at an index-space point (the fallback normal's probes).
    virtual double sample(const Vec3d& p) const = 0;
    virtual Vec3d gradientToWorld(const Vec3d& g) const = 0;
    /// march() (sign 0, no trace) of n <= kRaysInFlight rays at once (Marcher::marchN).
    virtual void marchN(int n, const Vec3d o[], const Vec3d d[], const double t0[], const double t1[],
                        detail::MarchHit hit[], bool got[]) const = 0;
};

using Tracers = std::vector<std::unique_ptr<Tracer>>;

/// A grid's MarchAccel with its type erased; built once per render, shared by all tasks.
struct Accel {
    virtual ~Accel() = default;
    /// The object's start-depth raster (start_depth.h); false if there is none.
    virtual bool startDepths(const Camera& cam, bool threaded, HugeVector<float>& out) const = 0;
    virtual size_t startBoxCount() const = 0;
};

template <typename BuildT>
struct AccelT final : Accel {
    const nanovdb::NanoGrid<BuildT>& grid;
    detail::MarchAccel<BuildT> a;
    AccelT(const nanovdb::NanoGrid<BuildT>& g, bool threaded, LazyLeaves* lazy) : grid(g), a(g, threaded, lazy) {}
    size_t startBoxCount() const override { return a.startBoxes.size(); }
    bool startDepths(const Camera& cam, bool threaded, HugeVector<float>& out) const override {
        if (!a.startBoxesValid) return false;
        auto box = [&](size_t i) {
            const auto& b = a.startBoxes[i];
            return IndexBoxD{Vec3d(b.lo[0], b.lo[1], b.lo[2]), Vec3d(b.hi[0] + 1.0, b.hi[1] + 1.0, b.hi[2] + 1.0)};
        };
        auto world = [&](double x, double y, double z) {
            const auto w = grid.indexToWorld(nanovdb::Vec3d(x, y, z));
            return Vec3d(w[0], w[1], w[2]);
        };
        AffineMap toWorld;
        toWorld.origin = world(0, 0, 0);
        for (int a = 0; a < 3; ++a) toWorld.axis[a] = world(a == 0, a == 1, a == 2) - toWorld.origin;
        return dmap::startDepths(cam, a.startBoxes.size(), box, toWorld, kStartMarginVoxels * grid.voxelSize()[0],
                                 threaded, out);
    }
};

template <typename BuildT>
struct TracerT final : Tracer {
    using GridT = nanovdb::NanoGrid<BuildT>;
    detail::Marcher<BuildT> m;
    Vec3d lo{0.0}, hi{-1.0};
    bool empty = true;

    TracerT(const GridT& grid, const detail::MarchAccel<BuildT>& accel, double quantVoxels) : m(grid, accel, quantVoxels) {
        const auto b = grid.indexBBox();
        empty = grid.activeVoxelCount() == 0 || b.empty();
        if (!empty) {
            lo = Vec3d(b.min()[0] - 1.0, b.min()[1] - 1.0, b.min()[2] - 1.0);
            hi = Vec3d(b.max()[0] + 1.0, b.max()[1] + 1.0, b.max()[2] + 1.0);
        }
    }
    bool clip(const Ray& ray, Vec3d& o, Vec3d& d, double& t0, double& t1) const override {
        if (empty) return false;
        const auto& g = m.grid();
        if (!(ray.origin == lastWorldOrigin)) { // perspective: every ray starts at the eye
            const auto oi = g.worldToIndex(nanovdb::Vec3d(ray.origin[0], ray.origin[1], ray.origin[2]));
            lastWorldOrigin = ray.origin;
            lastIndexOrigin = Vec3d(oi[0], oi[1], oi[2]);
        }
        o = lastIndexOrigin;
        d = mul(ray.dir, false); // worldToIndexDir, without NanoVDB's fma() library calls
        return detail::clipBox(o, d, lo, hi, t0, t1);
    }
    mutable Vec3d lastWorldOrigin{std::numeric_limits<double>::quiet_NaN()}, lastIndexOrigin{0.0};
    bool march(const Vec3d& o, const Vec3d& d, double t0, double t1, int sign, detail::MarchHit& hit,
               detail::NoTrace trace) const override {
        return m.march(o, d, t0, t1, sign, hit, trace);
    }
    bool march(const Vec3d& o, const Vec3d& d, double t0, double t1, int sign, detail::MarchHit& hit,
               detail::StreamTrace trace) const override {
        return m.march(o, d, t0, t1, sign, hit, trace);
    }
    void stencil(const Vec3d& p, double& f0, double fm[3], double fp[3]) const override { m.stencil(p, f0, fm, fp); }
    double sample(const Vec3d& p) const override { return m.sample(p); }
    void marchN(int n, const Vec3d o[], const Vec3d d[], const double t0[], const double t1[], detail::MarchHit hit[],
                bool got[]) const override {
        m.template marchN<kRaysInFlight>(n, o, d, t0, t1, hit, got);
    }
    Vec3d gradientToWorld(const Vec3d& g) const override { return mul(g, true); } // indexToWorldGrad
    /// The grid's inverse map matrix (or its transpose) times v: NanoVDB's
    /// worldToIndexDir / indexToWorldGrad with plain multiply-adds (its fma() is a
    /// library call without -mfma).
    Vec3d mul(const Vec3d& v, bool transpose) const {
        const double* M = m.grid().map().mInvMatD;
        const int r = transpose ? 1 : 3, c = transpose ? 3 : 1; // element (i, j) at M[i * r + j * c]
        return Vec3d(v[0] * M[0] + v[1] * M[c] + v[2] * M[2 * c], v[0] * M[r] + v[1] * M[r + c] + v[2] * M[r + 2 * c],
                     v[0] * M[2 * r] + v[1] * M[2 * r + c] + v[2] * M[2 * r + 2 * c]);
    }
};

template <typename BuildT>
std::unique_ptr<Accel> makeAccelT(const RenderObject& o, bool threaded) {
    return std::make_unique<AccelT<BuildT>>(*o.handle.grid<BuildT>(), threaded, o.lazyLeaves.get());
}

std::unique_ptr<Accel> makeAccel(const RenderObject& o, bool threaded) {
    switch (o.encoding) {
    case Encoding::Fp16: return makeAccelT<nanovdb::Fp16>(o, threaded);
    case Encoding::Fp8: return makeAccelT<nanovdb::Fp8>(o, threaded);
    default: return makeAccelT<float>(o, threaded);
    }
}

template <typename BuildT>
std::unique_ptr<Tracer> makeTracerT(const RenderObject& o, const Accel& accel) {
    const auto* grid = o.handle.grid<BuildT>();
    const double vs = grid->voxelSize()[0];
    const double halfWidth = double(grid->tree().background()) / vs;
    return std::make_unique<TracerT<BuildT>>(*grid, static_cast<const AccelT<BuildT>&>(accel).a,
                                             errorBoundVoxels(o.encoding, halfWidth, vs));
}

std::unique_ptr<Tracer> makeTracer(const RenderObject& o, const Accel& accel) {
    switch (o.encoding) {
    case Encoding::Fp16: return makeTracerT<nanovdb::Fp16>(o, accel);
    case Encoding::Fp8: return makeTracerT<nanovdb::Fp8>(o, accel);
    default: return makeTracerT<float>(o, accel);
    }
}

struct ObjAcc {
    long long hits = 0, irregular = 0;
    double sumErr = 0.0, maxErr = 0.0, sumHit = 0.0, maxHit = 0.0;
    std::vector<float> errors;
};

/// What one sample returns besides colour: the first hit, for AOVs.
struct SampleInfo {
    bool hit = false;
    double depth = 0.0;
    Vec3d normal{0.0};
    double errorDeg = 0.0;
    bool irregular = false;
};

struct Context {
    const std::vector<RenderObject>& objects;
    const Camera& camera;
    const RenderSettings& settings;
    std::vector<Light> lights;
};

struct ObjRay {
    Vec3d o, d;
    double from = 0.0, to = 0.0;
    int sign = 0;
    bool active = false, haveHit = false;
    detail::MarchHit hit;
};

/// Angle between a unit vector and a direction of any non-zero length. (The exact
/// normal of a box just outside a face can come back unnormalised, because
/// openvdb's Vec3::normalize leaves vectors shorter than 1e-7 as they are.)
double angleDeg(const Vec3d& a, const Vec3d& dir) {
    const double len = dir.length();
    const Vec3d b = len > 0.0 ? dir / len : dir;
    const double c = std::max(-1.0, std::min(1.0, a.dot(b)));
    return std::acos(c) * 180.0 / M_PI;
}

/// The field at a hit and one voxel either side per axis (Tracer::stencil).
struct Stencil {
    double f0, fm[3], fp[3];
};

/// The fallback normal of an irregular hit p (docs/rendering.md): of the central
/// difference g, the per-axis smoother one-sided difference (the side whose 2-voxel
/// second difference is smaller) and the 8 one-sided combinations, the direction
/// along which the field grows fastest over kFallbackProbeVoxels, a distance growing
/// by at most that much and by exactly that much along the normal; g stays unless
/// another grows more by kFallbackGrowthMargin. A direction that wins is refined by
/// a pattern search of the fastest growth (steps of 8 down to 0.5 degrees).
/// sample(q): the field (voxels) at index point q.
/// halfWidth: the band's (voxels); a band under kFallbackProbeVoxels + 0.5 voxels
/// shortens the probe to halfWidth - 0.5 and the margin with it, so that the probes'
/// cells stay inside the band instead of saturating at the background; below
/// kNormalStencilHalfWidth (where the render warns) the central difference stays
/// (measured: at half-width 1.5 the radius-1.5 sphere got worse, 2.98 against 2.18
/// degrees; at 2 and 2.5 no sphere changed and the cube improved).
template <class Sample, class Trace>
Vec3d growthFallback(const Stencil& st, const Vec3d& g, const Vec3d& p, double halfWidth, const Sample& sample,
                     const Trace& trace) {
    if (halfWidth < kNormalStencilHalfWidth) {
        trace([&](std::ostream& os) { os << "  fallback off: the band is too narrow for its probes\n"; });
        return g;
    }
    const double f0 = st.f0, t = std::min(kFallbackProbeVoxels, halfWidth - 0.5);
    const double margin = kFallbackGrowthMargin * t / kFallbackProbeVoxels;
    Vec3d smoother;
    for (int a = 0; a < 3; ++a) {
        Vec3d e(0.0);
        e[a] = 2.0;
        const double kf = std::abs(sample(p + e) - 2.0 * st.fp[a] + f0), kb = std::abs(sample(p - e) - 2.0 * st.fm[a] + f0);
        smoother[a] = kf < kb ? st.fp[a] - f0 : f0 - st.fm[a];
    }
    auto growth = [&](const Vec3d& c) { return sample(p + c * (t / c.length())); };
    Vec3d best = g;
    double bestGrowth = g.length() > 0.0 ? growth(g) + margin : -1e300;
    auto consider = [&](const Vec3d& c) {
        if (!(c.length() > 0.0)) return;
        const double gr = growth(c);
        if (gr > bestGrowth) {
            bestGrowth = gr;
            best = c;
        }
    };
    consider(smoother);
    for (int m = 0; m < 8; ++m) {
        Vec3d c;
        for (int a = 0; a < 3; ++a) c[a] = (m >> a) & 1 ? st.fp[a] - f0 : f0 - st.fm[a];
        consider(c);
    }
    if (best == g) {
        trace([&](std::ostream& os) { os << "  fallback kept the central difference (no direction grows faster)\n"; });
        return g;
    }
    const Vec3d n = refineFastestGrowth(best.unit(), bestGrowth, growth);
    trace([&](std::ostream& os) { os << "  fallback fastest growth " << n << " (" << bestGrowth - f0 << " over " << t << " voxels)\n"; });
    return n;
}

/// Outward normal (index-space gradient, voxel per voxel) at a hit p, with the
/// irregularity test and the fallback, from the stencil there (sample: the field
/// for the fallback's probes).
/// Plain: the caller knows the object has distance normals (no normal field), so
/// the test is compiled out of the plain pixel loop (renderTile<true>).
template <bool Plain, class Sample, class Trace>
Vec3d estimateGradient(const Stencil& st, const RenderObject& obj, const Vec3d& p, bool fallback, bool& irregular,
                       const Sample& sample, const Trace& trace) {
    const double* fm = st.fm;
    const double* fp = st.fp;
    Vec3d g(0.5 * (fp[0] - fm[0]), 0.5 * (fp[1] - fm[1]), 0.5 * (fp[2] - fm[2]));
    const double dev = std::abs(g.length() - 1.0);
    irregular = dev > kIrregularGradientTolerance;
    trace([&](std::ostream& os) { os << "  gradient " << g << " |g|=" << g.length() << (irregular ? " IRREGULAR" : "") << "\n"; });
    if constexpr (!Plain) {
        if (obj.normals.kind != NormalsSpec::Kind::Distance && obj.normalField) {
            const Vec3d n = obj.normalField->outward(p);
            if (n.length() > 0.0) return n;
            return g; // the mask is flat over the stencil: keep the distance normal
        }
    } else {
        (void)obj;
        (void)p;
    }
    if (irregular && fallback) return growthFallback(st, g, p, nanoBackground(obj.handle) / obj.voxelSize, sample, trace);
    return g;
}

/// x^e for 0 < x <= 1: binary powering for whole exponents up to 1024 (the usual
/// Phong shininess; a few multiplications instead of pow), pow otherwise.
double specularPower(double x, double e) {
    if (e >= 0.0 && e <= 1024.0 && double(unsigned(e)) == e) { // no std::floor call
        unsigned n = unsigned(e);
        double r = 1.0;
        for (double b = x; n; n >>= 1, b *= b)
            if (n & 1) r *= b;
        return r;
    }
    return std::pow(x, e);
}

Vec3d shade(const Material& m, const Vec3d& n, const Vec3d& view, const std::vector<Light>& lights) {
    Vec3d col = m.color * m.ambient;
    for (const Light& l : lights) {
        const Vec3d L = -l.direction;
        const double ndl = n.dot(L);
        if (ndl <= 0.0) continue;
        col += Vec3d(l.color[0] * m.color[0], l.color[1] * m.color[1], l.color[2] * m.color[2]) * (m.diffuse * ndl);
        const Vec3d r = n * (2.0 * ndl) - L;
        const double rv = r.dot(view);
        if (rv > 0.0 && m.specular > 0.0) col += l.color * (m.specular * specularPower(rv, m.shininess));
    }
    return col;
}

/// True where an object's start-depth raster (null: none) says the pixel's rays
/// cross nothing of it.
bool noStart(const float* start, size_t pixel) {
    return start && !(start[pixel] < std::numeric_limits<float>::infinity());
}

/// A first march from the raster's bound: from raised to it; false if the bound
/// lies beyond to (no crossing in the box). No raster: true, from unchanged.
bool startFrom(const float* start, size_t pixel, double& from, double to) {
    if (!start) return true;
    const double ts = double(start[pixel]);
    if (!(ts <= to)) return false;
    from = std::max(from, ts);
    return true;
}

/// The rest-frame point of world point xw under motion m.
Vec3d restPoint(const RigidMotion& m, const Vec3d& xw) { return m.rotation.transpose() * (xw - m.translation); }

/// A shaded surface crossing: world normal (unit, outward), point, colour and the
/// normal's error against an analytic object's exact normal (0 if none).
struct ShadedHit {
    Vec3d colour, normal, point;
    double errorDeg = 0.0;
};

/// The normal of object k's hit (estimateGradient, from the stencil st at the hit),
/// its statistics in acc (if not null), the first-hit record in info (AOVs), and
/// its Phong colour.
template <bool Plain, class Trace>
ShadedHit shadeHit(const Context& ctx, const Tracer& tr, size_t k, const Ray& ray, const detail::MarchHit& hit,
                   const Stencil& st, std::vector<ObjAcc>* acc, SampleInfo& info, const Trace& trace) {
    const RenderObject& obj = ctx.objects[k];
    ShadedHit h;
    bool irregular = false;
    const Vec3d gi = estimateGradient<Plain>(st, obj, hit.ijk, ctx.settings.irregularFallback, irregular,
                                             [&](const Vec3d& q) { return tr.sample(q); }, trace);
    Vec3d nw = tr.gradientToWorld(gi);
    const double len = nw.length();
    h.normal = nw = len > 0.0 ? nw * (1.0 / len) : -ray.dir;
    const Vec3d xw = h.point = ray(hit.t);
    double& err = h.errorDeg;
    // The analytic source lies in the rest frame: the hit and the normal go back there.
    const bool moved = !obj.motion.identity();
    const Vec3d xr = moved ? restPoint(obj.motion, xw) : xw;
    const Vec3d nr = moved ? obj.motion.rotation.transpose() * nw : nw;
    if (acc) {
        ObjAcc& a = (*acc)[k];
        ++a.hits;
        a.irregular += irregular;
        if (obj.exact) {
            err = angleDeg(nr, obj.exact->normal(xr));
            const double he = std::abs(obj.exact->distance(xr)) / obj.voxelSize;
            a.sumErr += err;
            a.maxErr = std::max(a.maxErr, err);
            a.sumHit += he;
            a.maxHit = std::max(a.maxHit, he);
            a.errors.push_back(float(err));
        }
    } else if (obj.exact) {
        err = angleDeg(nr, obj.exact->normal(xr));
    }
    if (!info.hit) {
        info.hit = true;
        info.depth = hit.t;
        info.normal = nw;
        info.errorDeg = err;
        info.irregular = irregular;
    }
    const Vec3d nf = nw.dot(ray.dir) > 0.0 ? -nw : nw; // face the viewer (back faces, camera inside)
    h.colour = shade(obj.material, nf, -ray.dir, ctx.lights);
    return h;
}

/// traceSample() for a scene of one opaque object, for n <= kRaysInFlight rays
/// (pixels pixel[i]): the first hit is the only layer, so there is no per-object
/// state, layer loop or compositing; the same arithmetic (test "the
/// one-opaque-object path changes no pixel"). The rays that need a march are
/// packed and marched together (Tracer::marchN: their distance steps interleave).
/// start: the object's start-depth raster or null. Results in c[i] and info[i].
template <bool Plain>
void traceOpaqueN(const Context& ctx, const Tracer& tr, std::vector<ObjAcc>* acc, int n, const Ray ray[],
                  SampleInfo info[], const float* start, const size_t pixel[], std::array<double, 4> c[]) {
    const auto& bg = ctx.settings.background;
    Vec3d o[kRaysInFlight], d[kRaysInFlight];
    double from[kRaysInFlight], to[kRaysInFlight];
    int idx[kRaysInFlight], m = 0; // the rays that need a march, packed
    for (int i = 0; i < n; ++i) {
        info[i] = SampleInfo{};
        c[i] = {bg[0], bg[1], bg[2], bg[3]};
        if (!noStart(start, pixel[i]) && tr.clip(ray[i], o[m], d[m], from[m], to[m]) && startFrom(start, pixel[i], from[m], to[m]))
            idx[m++] = i;
    }
    detail::MarchHit hit[kRaysInFlight];
    bool got[kRaysInFlight];
    tr.marchN(m, o, d, from, to, hit, got);
    // The hits' stencils first: independent loads and lerps, so they overlap,
    // before the dependent chains of normalising and shading.
    Stencil st[kRaysInFlight];
    for (int j = 0; j < m; ++j)
        if (got[j]) tr.stencil(hit[j].ijk, st[j].f0, st[j].fm, st[j].fp);
    for (int j = 0; j < m; ++j)
        if (got[j]) {
            const int i = idx[j];
            const Vec3d col = shadeHit<Plain>(ctx, tr, 0, ray[i], hit[j], st[j], acc, info[i], detail::NoTrace{}).colour;
            c[i] = {col[0], col[1], col[2], 1.0}; // traceSample: weight 1, then + 0 * background
        }
}

/// Traces one camera ray through every object, compositing front to back.
/// starts: per object the start-depth raster (null: none), read at `pixel`
/// (startRasterIndex of the sample's pixel).
template <class Trace>
std::array<double, 4> traceSample(const Context& ctx, const Tracers& tracers,
                                  std::vector<ObjRay>& st, std::vector<ObjAcc>* acc, const Ray& ray, SampleInfo& info,
                                  const Trace& trace, const float* const* starts, size_t pixel) {
    const size_t n = tracers.size();
    for (size_t k = 0; k < n; ++k) {
        ObjRay& s = st[k];
        s.sign = 0;
        s.haveHit = false;
        // No start depth at this pixel: the ray crosses nothing of this object.
        s.active = !(starts && noStart(starts[k], pixel)) && tracers[k]->clip(ray, s.o, s.d, s.from, s.to);
        trace([&](std::ostream& os) {
            os << "object " << ctx.objects[k].name
               << (s.active ? " box t=[" + std::to_string(s.from) + ", " + std::to_string(s.to) + "]" : " missed by the ray")
               << "\n";
        });
    }
    double r = 0.0, g = 0.0, b = 0.0, A = 0.0;
    info = SampleInfo{};
    for (int layer = 0; layer < kMaxLayers; ++layer) {
        int best = -1;
        for (size_t k = 0; k < n; ++k) {
            ObjRay& s = st[k];
            if (!s.active) continue;
            if (!s.haveHit) {
                double from = s.from;
                // First march: no sign change of the field before the raster's bound.
                if (s.sign == 0 && starts && !startFrom(starts[k], pixel, from, s.to)) {
                    s.active = false;
                    continue;
                }
                trace([&](std::ostream& os) { os << "march " << ctx.objects[k].name << " from t=" << from << "\n"; });
                s.haveHit = tracers[k]->march(s.o, s.d, from, s.to, s.sign, s.hit, trace);
                if (!s.haveHit) {
                    s.active = false;
                    continue;
                }
            }
            if (best < 0 || s.hit.t < st[best].hit.t) best = int(k);
        }
        if (best < 0) break;
        ObjRay& s = st[best];
        const RenderObject& obj = ctx.objects[best];
        Stencil sten;
        tracers[best]->stencil(s.hit.ijk, sten.f0, sten.fm, sten.fp);
        const ShadedHit h = shadeHit<false>(ctx, *tracers[best], size_t(best), ray, s.hit, sten, acc, info, trace);
        const Vec3d& c = h.colour;
        const Vec3d &nw = h.normal, &xw = h.point;
        const double err = h.errorDeg;
        const double alpha = std::max(0.0, std::min(1.0, obj.material.opacity));
        const double w = (1.0 - A) * alpha;
        r += w * c[0];
        g += w * c[1];
        b += w * c[2];
        A += w;
        trace([&](std::ostream& os) {
            os << "hit " << obj.name << " t=" << s.hit.t << " world " << xw << " normal " << nw << " colour " << c
               << " alpha " << alpha << " accumulated " << A
               << (obj.exact ? " normal error " + std::to_string(err) + " deg" : std::string()) << "\n";
            if (obj.exact)
                os << "exact normal " << obj.exact->normal(xw) << " exact distance " << obj.exact->distance(xw) << "\n";
        });
        if (A >= ctx.settings.opacityCutoff || alpha >= 1.0) break;
        s.from = s.hit.t + kRestartVoxels / s.d.length();
        s.sign = -s.hit.fromSign;
        s.haveHit = false;
    }
    const auto& bg = ctx.settings.background;
    return {r + (1.0 - A) * bg[0], g + (1.0 - A) * bg[1], b + (1.0 - A) * bg[2], A + (1.0 - A) * bg[3]};
}

/// Deterministic jitter in [0, 1) from the pixel and sample index (no shared RNG
/// state, so images do not depend on the thread schedule).
double jitter(uint32_t x, uint32_t y, uint32_t s, uint32_t axis) {
    uint64_t h = (uint64_t(x) * 0x9E3779B97F4A7C15ull) ^ (uint64_t(y) * 0xC2B2AE3D27D4EB4Full) ^
                 (uint64_t(s) * 0x165667B19E3779F9ull) ^ (uint64_t(axis) * 0x27D4EB2F165667C5ull);
    h ^= h >> 33;
    h *= 0xFF51AFD7ED558CCDull;
    h ^= h >> 33;
    h *= 0xC4CEB9FE1A85EC53ull;
    h ^= h >> 33;
    return double(h >> 11) * (1.0 / 9007199254740992.0);
}

using Accels = std::vector<std::unique_ptr<Accel>>;

Accels makeAccels(const std::vector<RenderObject>& objects, bool threaded) {
    Accels a;
    for (const auto& o : objects) a.push_back(makeAccel(o, threaded));
    return a;
}

} // namespace

struct RenderCache::Impl {
    Accels accels;
};

RenderCache::RenderCache() = default;
RenderCache::~RenderCache() = default;

namespace {

/// The objects' Accels: the cache's (built into it on first use), or built into own.
const Accels& cachedAccels(const std::vector<RenderObject>& objects, bool threaded, RenderCache* cache, Accels& own) {
    if (!cache) return own = makeAccels(objects, threaded);
    if (!cache->impl) {
        cache->impl = std::make_unique<RenderCache::Impl>();
        cache->impl->accels = makeAccels(objects, threaded);
    }
    if (cache->impl->accels.size() != objects.size())
        throw std::logic_error("render: a RenderCache reused with other objects");
    return cache->impl->accels;
}

/// Per object the start-depth raster (start_depth.h), where the settings ask for it
/// and its cost is within bounds.
struct StartRasters {
    std::vector<HugeVector<float>> data;
    std::vector<const float*> ptr; ///< per object: data, or null
    bool any = false;
    /// What traceSample() takes: null when no object has a raster.
    const float* const* get() const { return any ? ptr.data() : nullptr; }
};

StartRasters makeStartRasters(const Accels& accels, const Camera& camera, const RenderSettings& s) {
    StartRasters r;
    r.data.resize(accels.size());
    r.ptr.assign(accels.size(), nullptr);
    for (size_t k = 0; k < accels.size(); ++k)
        if (s.startRaster && accels[k]->startDepths(camera, s.threaded, r.data[k])) {
            r.ptr[k] = r.data[k].data();
            r.any = true;
        }
    return r;
}

Tracers makeTracers(const std::vector<RenderObject>& objects, const Accels& accels) {
    Tracers t;
    for (size_t k = 0; k < objects.size(); ++k) t.push_back(makeTracer(objects[k], *accels[k]));
    return t;
}



/// The image buffers of a render, sized after the memory check (throws
/// ResourceError). Unwritten (ImageBuffer): every pixel's tile writes it, touching
/// the pages in parallel.
RenderImage makeImage(const std::vector<RenderObject>& objects, const Camera& camera, const RenderSettings& s) {
    const int W = camera.width, H = camera.height;
    const double pixels = double(W) * double(H);
    int channels = 4 + (s.aov.depth ? 1 : 0) + (s.aov.normal ? 3 : 0) + (s.aov.error ? 1 : 0) + (s.aov.irregular ? 1 : 0);
    bool anyExact = false;
    for (const auto& o : objects) anyExact |= bool(o.exact);
    // Image buffers, the writer's copy, and per-hit errors for the p95 of analytic objects.
    // Plus the start-depth rasters (one float per 2x2 pixels and object).
    const double bytes = pixels * channels * 4.0 * 2.0 + (anyExact ? pixels * s.samples * 4.0 : 0.0) +
                         pixels * double(objects.size());
    checkMemoryBudget(bytes, "a " + std::to_string(W) + "x" + std::to_string(H) + " render with " +
                                 std::to_string(s.samples) + " samples per pixel",
                      "use a smaller --res or fewer --samples");
    RenderImage img;
    img.width = W;
    img.height = H;
    const bool bands = s.halfRgba && s.halfBands;
    if (s.halfRgba && !bands) img.rgbaHalf.resize(size_t(pixels) * 4);
    else if (!s.halfRgba) img.rgba.resize(size_t(pixels) * 4);
    if (s.aov.depth) img.depth.resize(size_t(pixels));
    if (s.aov.normal) img.normal.resize(size_t(pixels) * 3);
    if (s.aov.error) img.error.resize(size_t(pixels));
    if (s.aov.irregular) img.irregular.resize(size_t(pixels));
    return img;
}

/// RenderSettings::halfBands: per band of tiles its buffer (from a pool: a few
/// bands are in flight at a time) and the count of its tiles still to do; a band
/// is handed over when its last tile is done. Thread-safe.
class BandPool {
public:
    BandPool(const RenderSettings& s, int width, int height, int tilesX, int tilesY)
        : mS(s), mW(width), mH(height), mBuf(size_t(tilesY)), mLeft(new std::atomic<int>[size_t(tilesY)]) {
        for (int b = 0; b < tilesY; ++b) mLeft[size_t(b)] = tilesX;
    }
    /// The band's buffer (width * kTileSize RGBA half values), from the pool on first use.
    uint16_t* rows(int band) {
        std::lock_guard<std::mutex> lock(mMutex);
        std::unique_ptr<Band>& b = mBuf[size_t(band)];
        if (!b && mPool.empty()) {
            b = std::make_unique<Band>(size_t(mW) * kTileSize * 4);
        } else if (!b) {
            b = std::move(mPool.back());
            mPool.pop_back();
        }
        return b->data();
    }
    /// One tile of the band is done; the last one hands the band over.
    void tileDone(int band) {
        if (--mLeft[size_t(band)] == 0) handOver(band);
    }

private:
    using Band = std::vector<uint16_t, UninitAllocator<uint16_t>>;
    void handOver(int band) { // then back to the pool
        const Band* b;
        {
            std::lock_guard<std::mutex> lock(mMutex);
            b = mBuf[size_t(band)].get();
        }
        const int y0 = band * kTileSize;
        mS.halfBands(y0, std::min(kTileSize, mH - y0), b->data());
        std::lock_guard<std::mutex> lock(mMutex);
        mPool.push_back(std::move(mBuf[size_t(band)]));
    }
    const RenderSettings& mS;
    const int mW, mH;
    std::vector<std::unique_ptr<Band>> mPool, mBuf;
    std::unique_ptr<std::atomic<int>[]> mLeft;
    std::mutex mMutex;
};

/// What every tile of one render reads (and the image it writes).
struct Frame {
    const Context& ctx;
    RenderImage& img;
    BandPool* bands; ///< null: RGBA goes to img
    const StartRasters& starts;
    int tilesX;
    int nx, ny;       ///< the stratified samples' grid per pixel
    double tanHalf;
    bool oneOpaque;   ///< one opaque object: traceOpaqueN
    bool plain;       ///< and 1 sample, distance normals, no AOVs: renderTile<true>
};

/// The samples of pixel (x, y), summed into sum; the first's record in first.
void samplePixel(const Frame& f, const Tracers& tracers, std::vector<ObjRay>& st, std::vector<ObjAcc>& acc, int x, int y,
                 double sum[4], SampleInfo& first) {
    const RenderSettings& s = f.ctx.settings;
    const Camera& camera = f.ctx.camera;
    const float* start0 = f.starts.get() ? f.starts.get()[0] : nullptr;
    for (int k = 0; k < s.samples; ++k) {
        double px = x + 0.5, py = y + 0.5;
        if (s.samples > 1) {
            px = x + ((k % f.nx) + jitter(x, y, k, 0)) / f.nx;
            py = y + ((k / f.nx) + jitter(x, y, k, 1)) / f.ny;
        }
        SampleInfo info;
        const Ray ray = camera.ray(px, py, f.tanHalf);
        const size_t pixel = startRasterIndex(camera.width, x, y);
        std::array<double, 4> c;
        if (f.oneOpaque)
            traceOpaqueN<false>(f.ctx, *tracers[0], &acc, 1, &ray, &info, start0, &pixel, &c);
        else
            c = traceSample(f.ctx, tracers, st, &acc, ray, info, detail::NoTrace{}, f.starts.get(), pixel);
        for (int i = 0; i < 4; ++i) sum[i] += c[i];
        if (k == 0) first = info;
    }
}

/// Pixel (x, y)'s RGBA (to rowHalf with halfRgba, at x - x0) and AOVs.
template <bool Plain>
void writePixel(const Frame& f, int x, int y, int x0, const double sum[4], const SampleInfo& first, float* rowHalf) {
    const RenderSettings& s = f.ctx.settings;
    RenderImage& img = f.img;
    const double invSamples = 1.0 / s.samples;
    const size_t p = size_t(y) * img.width + x;
    if (s.halfRgba) {
        for (int i = 0; i < 4; ++i) rowHalf[4 * (x - x0) + i] = float(sum[i] * invSamples);
    } else {
        for (int i = 0; i < 4; ++i) img.rgba[4 * p + i] = float(sum[i] * invSamples);
    }
    if constexpr (!Plain) {
        if (s.aov.depth) img.depth[p] = first.hit ? float(first.depth) : 0.0f;
        if (s.aov.normal)
            for (int i = 0; i < 3; ++i) img.normal[3 * p + i] = float(first.normal[i]);
        if (s.aov.error) img.error[p] = float(first.errorDeg);
        if (s.aov.irregular) img.irregular[p] = first.irregular ? 1.0f : 0.0f;
    } else {
        (void)first;
    }
}

/// Every pixel of one tile; its statistics in acc. One opaque object with one
/// sample: pixels in groups of kRaysInFlight, their marches interleaved.
/// Plain (Frame::plain): that case with distance normals and no AOVs, the
/// per-pixel AOV writes and the per-hit normal-field test compiled out.
template <bool Plain>
void renderTile(const Frame& f, const Tracers& tracers, std::vector<ObjRay>& st, int tile, std::vector<ObjAcc>& acc) {
    const RenderSettings& s = f.ctx.settings;
    const Camera& camera = f.ctx.camera;
    const int W = camera.width, H = camera.height;
    const int x0 = (tile % f.tilesX) * kTileSize, y0 = (tile / f.tilesX) * kTileSize;
    const int x1 = std::min(W, x0 + kTileSize), y1 = std::min(H, y0 + kTileSize);
    const bool grouped = Plain || (f.oneOpaque && s.samples == 1);
    float rowHalf[4 * kTileSize]; // halfRgba: the row's RGBA, converted at its end
    uint16_t* const bandHalf = f.bands ? f.bands->rows(tile / f.tilesX) : nullptr; // lines y0 .. y0 + 15
    for (int y = y0; y < y1; ++y) {
        std::array<double, 4> groupC[kRaysInFlight];
        SampleInfo groupInfo[kRaysInFlight];
        for (int x = x0; x < x1; ++x) {
            double sum[4] = {0, 0, 0, 0};
            SampleInfo first;
            const int gi = (x - x0) % kRaysInFlight;
            if (grouped && gi == 0) {
                const int n = std::min(kRaysInFlight, x1 - x);
                Ray rays[kRaysInFlight];
                size_t pixels[kRaysInFlight];
                for (int i = 0; i < n; ++i) {
                    rays[i] = camera.ray(x + i + 0.5, y + 0.5, f.tanHalf);
                    pixels[i] = startRasterIndex(W, x + i, y);
                }
                traceOpaqueN<Plain>(f.ctx, *tracers[0], &acc, n, rays, groupInfo, f.starts.get() ? f.starts.get()[0] : nullptr,
                             pixels, groupC);
            }
            if constexpr (Plain) {
                for (int j = 0; j < 4; ++j) sum[j] += groupC[gi][j];
                first = groupInfo[gi];
                (void)st;
            } else if (grouped) { // the group's result for this pixel (sum = 0 + c, as samplePixel's)
                for (int j = 0; j < 4; ++j) sum[j] += groupC[gi][j];
                first = groupInfo[gi];
            } else {
                samplePixel(f, tracers, st, acc, x, y, sum, first);
            }
            writePixel<Plain>(f, x, y, x0, sum, first, rowHalf);
        }
        if (s.halfRgba)
            floatsToHalf(rowHalf, 1, f.bands ? bandHalf + 4 * (size_t(y - y0) * W + x0) : &f.img.rgbaHalf[4 * (size_t(y) * W + x0)],
                         size_t(4 * (x1 - x0)));
    }
}

/// The objects' statistics, merged in tile order: identical for any thread count.
RenderStats mergeStats(const std::vector<RenderObject>& objects, const std::vector<std::vector<ObjAcc>>& tileAcc,
                       long long rays) {
    RenderStats stats;
    stats.rays = rays;
    for (size_t k = 0; k < objects.size(); ++k) {
        ObjectStats os;
        os.name = objects[k].name;
        os.analytic = bool(objects[k].exact);
        double sumErr = 0.0, sumHit = 0.0;
        std::vector<float> errors;
        for (const auto& ta : tileAcc) {
            const ObjAcc& a = ta[k];
            os.hits += a.hits;
            os.irregular += a.irregular;
            sumErr += a.sumErr;
            sumHit += a.sumHit;
            os.normalErrorDeg.max = std::max(os.normalErrorDeg.max, a.maxErr);
            os.hitErrorMaxVoxels = std::max(os.hitErrorMaxVoxels, a.maxHit);
            errors.insert(errors.end(), a.errors.begin(), a.errors.end());
        }
        if (os.hits > 0) {
            os.normalErrorDeg.mean = sumErr / os.hits;
            os.hitErrorMeanVoxels = sumHit / os.hits;
        }
        if (!errors.empty()) {
            const size_t i = size_t(std::floor(0.95 * double(errors.size() - 1)));
            std::nth_element(errors.begin(), errors.begin() + i, errors.end());
            os.normalErrorDeg.p95 = errors[i];
        }
        stats.objects.push_back(os);
    }
    return stats;
}

} // namespace

std::vector<Light> defaultLights(const Camera& c) {
    Vec3d key = c.forward + c.up * -0.7 + c.right * 0.6;   // from above-left of the camera
    Vec3d fill = c.forward + c.right * -0.9 + c.up * 0.2;  // from the right, slightly below
    return {Light{key / key.length(), Vec3d(0.9)}, Light{fill / fill.length(), Vec3d(0.35)}};
}

BBoxd sceneBounds(const std::vector<RenderObject>& objects) {
    BBoxd box; // empty: min > max
    box.min() = Vec3d(std::numeric_limits<double>::max());
    box.max() = Vec3d(-std::numeric_limits<double>::max());
    for (const auto& o : objects) {
        const auto* meta = o.handle.gridMetaData();
        if (!meta || meta->activeVoxelCount() == 0) continue;
        const auto& wb = meta->worldBBox();
        for (int a = 0; a < 3; ++a) {
            box.min()[a] = std::min(box.min()[a], wb.min()[a]);
            box.max()[a] = std::max(box.max()[a], wb.max()[a]);
        }
    }
    return box;
}

void setMotion(RenderObject& o, const RigidMotion& motion) {
    auto* grid = reinterpret_cast<nanovdb::GridData*>(o.handle.data());
    if (!grid) return;
    if (!o.restMap) {
        if (motion.identity()) return;
        o.restMap = grid->mMap;
    }
    const nanovdb::Map& rest = *o.restMap;
    const Mat3d& R = motion.rotation;
    // world = R (M x + v) + T: matrix R M, inverse M^-1 R^T, translation R v + T.
    double mat[9], inv[9], vec[3];
    for (int i = 0; i < 3; ++i) {
        vec[i] = motion.translation[i];
        for (int j = 0; j < 3; ++j) {
            double m = 0.0, n = 0.0;
            for (int k = 0; k < 3; ++k) {
                m += R(i, k) * rest.mMatD[3 * k + j];
                n += rest.mInvMatD[3 * i + k] * R(j, k);
            }
            mat[3 * i + j] = m;
            inv[3 * i + j] = n;
            vec[i] += R(i, j) * rest.mVecD[j];
        }
    }
    nanovdb::Map& map = grid->mMap;
    for (int i = 0; i < 9; ++i) {
        map.mMatD[i] = mat[i];
        map.mInvMatD[i] = inv[i];
        map.mMatF[i] = float(mat[i]);
        map.mInvMatF[i] = float(inv[i]);
    }
    for (int i = 0; i < 3; ++i) {
        map.mVecD[i] = vec[i];
        map.mVecF[i] = float(vec[i]);
    }
    // The world box of the moved index box's corners.
    const auto& ib = o.handle.gridMetaData()->indexBBox();
    nanovdb::BBox<nanovdb::Vec3d> wb;
    for (int c = 0; c < 8; ++c) {
        const nanovdb::Vec3d x(c & 1 ? ib.max()[0] : ib.min()[0], c & 2 ? ib.max()[1] : ib.min()[1],
                               c & 4 ? ib.max()[2] : ib.min()[2]);
        wb.expand(map.applyMap(x));
    }
    grid->mWorldBBox = wb;
    o.motion = motion;
}

RenderObject prepareObject(NanoHandle handle, const SceneObject& spec, std::shared_ptr<LazyLeaves> lazy) {
    RenderObject r;
    r.encoding = nanoEncoding(handle);
    const auto* meta = handle.gridMetaData();
    const auto vs = meta->voxelSize();
    if (std::abs(vs[0] - vs[1]) > 1e-9 * vs[0] || std::abs(vs[0] - vs[2]) > 1e-9 * vs[0])
        throw UserError("grid \"" + std::string(meta->shortGridName()) + "\" has non-uniform voxels; dmap renders uniform voxels only");
    r.voxelSize = vs[0];
    r.name = spec.name;
    r.material = spec.material;
    r.normals = spec.normals;
    r.handle = std::move(handle);
    if (lazy && (r.encoding != Encoding::Float || !r.handle.grid<float>() ||
                 lazy->count() != r.handle.grid<float>()->tree().nodeCount(0)))
        throw std::logic_error("prepareObject: lazy leaves of another grid");
    if (lazy && r.normals.kind != NormalsSpec::Kind::Distance) lazy->completeGrid(); // the field reads every voxel
    else r.lazyLeaves = std::move(lazy);
    if (r.normals.kind != NormalsSpec::Kind::Distance) r.normalField = buildNormalField(r.handle, r.normals);
    return r;
}

RenderResult render(const std::vector<RenderObject>& objects, const Camera& camera, const RenderSettings& s,
                    RenderCache* cache) {
    const auto t0 = Clock::now();
    const int W = camera.width, H = camera.height;
    if (W < 1 || H < 1) throw UserError("image size must be at least 1x1");
    if (s.samples < 1) throw UserError("samples must be >= 1");
#ifdef DMAP_RENDER_PLAIN_ONLY
    // The measuring build (docs/performance.md): one opaque object, one sample,
    // distance normals, no AOVs; anything else is refused, never rendered wrong.
    const AovFlags& a = s.aov;
    if (objects.size() != 1 || objects[0].material.opacity < 1.0 || s.samples != 1 || !s.oneObjectPath || a.depth ||
        a.normal || a.error || a.irregular || objects[0].normals.kind != NormalsSpec::Kind::Distance) // = !plain below
        throw UserError("this dmap was built with DMAP_RENDER_PLAIN_ONLY: it renders one opaque object, 1 sample, "
                        "distance normals, no AOVs");
#endif
    RenderResult res;
    res.image = makeImage(objects, camera, s);

    // Tiles, their statistics, and the bands of tiles handed over as they finish.
    const int tilesX = (W + kTileSize - 1) / kTileSize, tilesY = (H + kTileSize - 1) / kTileSize;
    const int nTiles = tilesX * tilesY;
    std::vector<std::vector<ObjAcc>> tileAcc(size_t(nTiles), std::vector<ObjAcc>(objects.size()));
    std::optional<BandPool> bands;
    if (s.halfRgba && s.halfBands) bands.emplace(s, W, H, tilesX, tilesY);

    // The grids' acceleration and the start rasters, shared by every tile.
    const Context ctx{objects, camera, s, s.lights.empty() ? defaultLights(camera) : s.lights};
    Accels own;
    const Accels& accels = cachedAccels(objects, s.threaded, cache, own);
    const StartRasters starts = makeStartRasters(accels, camera, s);
    const int nx = int(std::ceil(std::sqrt(double(s.samples))));
    const bool oneOpaque = s.oneObjectPath && objects.size() == 1 && objects[0].material.opacity >= 1.0;
    const AovFlags& aov = s.aov;
    const bool plain = oneOpaque && s.samples == 1 && !aov.depth && !aov.normal && !aov.error && !aov.irregular &&
                       objects[0].normals.kind == NormalsSpec::Kind::Distance;
    const Frame frame{ctx,       res.image, bands ? &*bands : nullptr, starts, tilesX, nx, (s.samples + nx - 1) / nx,
                      camera.tanHalfFov(), oneOpaque, plain};

    std::atomic<int> done{0};
    std::mutex progressMutex;
    const int progressEvery = std::max(1, nTiles / 200);
    auto renderTiles = [&](int first, int last) {
        const Tracers tracers = makeTracers(objects, accels); // one accessor per object per task
        std::vector<ObjRay> st(objects.size());
        for (int tile = first; tile < last; ++tile) {
#ifdef DMAP_RENDER_PLAIN_ONLY
            renderTile<true>(frame, tracers, st, tile, tileAcc[size_t(tile)]); // the general loop is not compiled
#else
            if (frame.plain) renderTile<true>(frame, tracers, st, tile, tileAcc[size_t(tile)]);
            else renderTile<false>(frame, tracers, st, tile, tileAcc[size_t(tile)]);
#endif
            if (bands) bands->tileDone(tile / tilesX);
            const int d = ++done;
            if (s.progress && (d % progressEvery == 0 || d == nTiles)) {
                std::lock_guard<std::mutex> lock(progressMutex);
                s.progress(double(d) / nTiles);
            }
        }
    };
    if (s.threaded)
        tbb::parallel_for(tbb::blocked_range<int>(0, nTiles, 1),
                          [&](const tbb::blocked_range<int>& r) { renderTiles(r.begin(), r.end()); });
    else
        renderTiles(0, nTiles);

    res.stats = mergeStats(objects, tileAcc, (long long)W * H * s.samples);
    res.stats.work.compositingLoop = !frame.oneOpaque;
    res.stats.work.generalPixelLoop = !frame.plain;
    for (const float* p : starts.ptr) res.stats.work.startRasters += p != nullptr;
    res.stats.work.rgbaImage = !bands;
    res.stats.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return res;
}

std::array<float, 4> debugPixel(const std::vector<RenderObject>& objects, const Camera& camera,
                                const RenderSettings& s, int x, int y, std::ostream& log) {
    if (x < 0 || y < 0 || x >= camera.width || y >= camera.height)
        throw UserError("--debug-pixel " + std::to_string(x) + "," + std::to_string(y) + " is outside the " +
                        std::to_string(camera.width) + "x" + std::to_string(camera.height) + " image");
    Context ctx{objects, camera, s, s.lights.empty() ? defaultLights(camera) : s.lights};
    const Accels accels = makeAccels(objects, s.threaded);
    const auto tracers = makeTracers(objects, accels);
    const StartRasters starts = makeStartRasters(accels, camera, s);
    std::vector<ObjRay> st(objects.size());
    const Ray ray = camera.ray(x + 0.5, y + 0.5);
    const size_t pixel = startRasterIndex(camera.width, x, y);
    log << "pixel " << x << "," << y << " ray origin " << ray.origin << " direction " << ray.dir << "\n";
    for (size_t k = 0; k < objects.size(); ++k)
        log << "object " << objects[k].name << " start depth "
            << (starts.ptr[k] ? std::to_string(starts.ptr[k][pixel]) : std::string("(no prepass)")) << " ("
            << accels[k]->startBoxCount() << " start boxes)\n";
    SampleInfo info;
    const auto c = traceSample(ctx, tracers, st, nullptr, ray, info, detail::StreamTrace{&log}, starts.get(), pixel);
    log << "rgba " << c[0] << " " << c[1] << " " << c[2] << " " << c[3] << "\n";
    return {float(c[0]), float(c[1]), float(c[2]), float(c[3])};
}

} // namespace dmap
