// Marcher internals: the per-node slot distances against brute force, and the
// accelerated march (slot leaps, cell masks, distance steps) against a plain
// dense walk of the trilinear field along random rays, for float and fp8 grids.
#include "core/levelset/nano.h"
#include "render/march.h"
#include "render/renderer.h"

#include "cli/build.h"

#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <random>

using namespace dmap;

namespace {

NanoHandle makeGrid(const ShapeParams& shape, double voxelSize, Encoding enc) {
    SceneObject so;
    so.name = "g";
    std::visit([&](const auto& s) { so.source = s; }, shape);
    so.voxelSize = voxelSize;
    so.encoding = enc;
    BuildOptions opt;
    auto built = buildObject(so, opt);
    REQUIRE(built.size() == 1);
    return toNano(*built[0].grid, enc == Encoding::Half ? Encoding::Float : enc, NanoUse::Render);
}

/// Trilinear field (voxels) straight from the tree accessor: no gathering, no masks.
template <typename BuildT>
double refSample(const nanovdb::DefaultReadAccessor<BuildT>& acc, const Vec3d& p, double invVs) {
    const double fx = std::floor(p[0]), fy = std::floor(p[1]), fz = std::floor(p[2]);
    const nanovdb::Coord c{int(fx), int(fy), int(fz)};
    double v[8];
    for (int i = 0; i < 8; ++i) v[i] = double(acc.getValue(c.offsetBy((i >> 2) & 1, (i >> 1) & 1, i & 1))) * invVs;
    return detail::trilinear(v, p[0] - fx, p[1] - fy, p[2] - fz);
}

/// What the marcher tests share: h's grid, its MarchAccel, a Marcher over both, an
/// accessor, and the index box grown by a voxel (the renderer's clip box).
template <typename BuildT>
struct MarchSetup {
    const nanovdb::NanoGrid<BuildT>& grid;
    const double invVs;
    const detail::MarchAccel<BuildT> accel;
    const detail::Marcher<BuildT> m;
    const nanovdb::DefaultReadAccessor<BuildT> acc;
    Vec3d lo, hi;
    explicit MarchSetup(const NanoHandle& h)
        : grid(checked(h)), invVs(1.0 / grid.voxelSize()[0]), accel(grid, true), m(grid, accel, 0.0), acc(grid.getAccessor()) {
        const auto b = grid.indexBBox();
        lo = Vec3d(b.min()[0] - 1.0, b.min()[1] - 1.0, b.min()[2] - 1.0);
        hi = Vec3d(b.max()[0] + 1.0, b.max()[1] + 1.0, b.max()[2] + 1.0);
    }
    static const nanovdb::NanoGrid<BuildT>& checked(const NanoHandle& h) {
        const auto* g = h.grid<BuildT>();
        REQUIRE(g);
        return *g;
    }
};

/// Shoots rays from random points (outside and inside) towards random targets in
/// the grid box; the marcher's first crossing must match the first sign change of
/// the field sampled every kDenseStepVoxels along the ray.
template <typename BuildT>
void compareWithDenseWalk(const NanoHandle& h, int rays, unsigned seed) {
    constexpr double kDenseStepVoxels = 0.02;
    const MarchSetup<BuildT> s(h);
    const auto &m = s.m, &acc = s.acc;
    const double invVs = s.invVs;
    const Vec3d &lo = s.lo, &hi = s.hi;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    auto inBox = [&](double margin) {
        Vec3d p;
        for (int a = 0; a < 3; ++a) p[a] = lo[a] - margin + (hi[a] - lo[a] + 2.0 * margin) * u(rng);
        return p;
    };
    int hits = 0, agree = 0, tested = 0;
    for (int k = 0; k < rays; ++k) {
        const Vec3d o = inBox(k % 3 == 0 ? 0.0 : 20.0);
        Vec3d target;
        for (int a = 0; a < 3; ++a) target[a] = lo[a] + (hi[a] - lo[a]) * (0.3 + 0.4 * u(rng)); // the box's middle

        Vec3d d = target - o;
        if (d.length() < 1e-3) continue;
        // Index-space direction of a unit world ray: |d| = 1 / voxel size.
        d = d / d.length() * invVs;
        if (k % 7 == 0) d[k % 3] = 0.0; // axis-parallel planes (+-0 components)
        if (d.length() == 0.0) continue;
        double t0, t1;
        if (!detail::clipBox(o, d, lo, hi, t0, t1)) continue;
        ++tested;
        const double perVoxel = 1.0 / d.length();
        detail::MarchHit hit;
        const bool got = m.march(o, d, t0, t1, 0, hit);
        const int s0 = detail::signOf(refSample(acc, o + d * t0, invVs));
        double tRef = -1.0;
        for (double t = t0; t <= t1 + perVoxel; t += kDenseStepVoxels * perVoxel)
            if (detail::signOf(refSample(acc, o + d * t, invVs)) != s0) {
                tRef = t;
                break;
            }
        hits += tRef >= 0.0;
        if (tRef < 0.0) {
            // No sign change seen by the dense walk: a hit is allowed only where the
            // field really crosses zero between two dense samples.
            if (got) {
                const double before = refSample(acc, o + d * (hit.t - 1e-4 * perVoxel), invVs);
                const double after = refSample(acc, o + d * (hit.t + 1e-4 * perVoxel), invVs);
                CHECK(detail::signOf(before) != detail::signOf(after));
            }
            agree += !got;
            continue;
        }
        REQUIRE(got);
        // The marcher's crossing is at or before the first dense sample past zero,
        // and no more than one dense step before it unless the field really dips
        // through zero between two samples there.
        CHECK(hit.t <= tRef + 1e-9);
        if (hit.t < tRef - kDenseStepVoxels * perVoxel - 1e-9) {
            const double after = refSample(acc, o + d * (hit.t + 1e-4 * perVoxel), invVs);
            CHECK(detail::signOf(after) != s0);
        } else {
            ++agree;
        }
        CHECK(std::abs(refSample(acc, hit.ijk, invVs)) < 1e-3);
    }
    MESSAGE("rays " << tested << ", with a crossing " << hits << ", agreeing with the dense walk " << agree);
    CHECK(tested > rays / 2);
    CHECK(hits > tested / 10);
    CHECK(agree >= tested * 98 / 100); // only genuine between-sample crossings may differ
}

} // namespace

TEST_CASE("render march: slot distances equal the brute-force Chebyshev distance") {
    using Accel = detail::MarchAccel<float>;
    std::mt19937 rng(7);
    for (int trial = 0; trial < 40; ++trial) {
        uint16_t blocked[16][16] = {};
        const int n = trial == 0 ? 0 : (trial < 5 ? 1 : int(rng() % 60));
        for (int i = 0; i < n; ++i) blocked[rng() % 16][rng() % 16] |= uint16_t(1u << (rng() % 16));
        static uint8_t out[4096];
        Accel::slotDistances(blocked, out);
        for (int x = 0; x < 16; ++x)
            for (int y = 0; y < 16; ++y)
                for (int z = 0; z < 16; ++z) {
                    int best = Accel::kMaxSlotDistance;
                    for (int X = 0; X < 16; ++X)
                        for (int Y = 0; Y < 16; ++Y)
                            for (int Z = 0; Z < 16; ++Z)
                                if ((blocked[X][Y] >> Z) & 1)
                                    best = std::min(best, std::max({std::abs(X - x), std::abs(Y - y), std::abs(Z - z)}));
                    REQUIRE(int(out[x * 256 + y * 16 + z]) == best);
                }
    }
}

TEST_CASE("render march: accelerated march finds the dense walk's first crossing") {
    SUBCASE("sphere, float") { compareWithDenseWalk<float>(makeGrid(Sphere{Vec3d(0.3, -0.2, 0.1), 12.0}, 0.5, Encoding::Float), 2000, 1); }
    SUBCASE("torus, fp8") {
        compareWithDenseWalk<nanovdb::Fp8>(makeGrid(Torus{Vec3d(0.0), 10.0, 3.0}, 0.5, Encoding::Fp8), 2000, 2);
    }
    SUBCASE("thin rotated plate, float") {
        compareWithDenseWalk<float>(makeGrid(Box{Vec3d(0.0), Vec3d(40, 40, 1.2), Vec3d(20, 10, 0)}, 1.0, Encoding::Float), 2000, 3);
    }
    SUBCASE("small sphere of radius 1.5 voxels, fp16") {
        compareWithDenseWalk<nanovdb::Fp16>(makeGrid(Sphere{Vec3d(0.3, 0.1, -0.2), 1.5}, 1.0, Encoding::Fp16), 2000, 4);
    }
}

namespace {

/// Marcher::stencil (gathered rows, float lerps) against the 7 trilinear samples
/// taken one by one from the accessor in double, at random points of the band:
/// cells on every leaf face and corner, leaves next to tiles, and the band's edge.
template <typename BuildT>
void compareStencil(const NanoHandle& h, unsigned seed) {
    const MarchSetup<BuildT> s(h);
    const auto &m = s.m, &acc = s.acc;
    const double invVs = s.invVs;
    const auto b = s.grid.indexBBox();
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    double worst = 0.0;
    int faces = 0;
    for (int k = 0; k < 20000; ++k) {
        Vec3d p;
        for (int a = 0; a < 3; ++a) p[a] = b.min()[a] - 2.0 + (b.max()[a] - b.min()[a] + 4.0) * u(rng);
        // Every fourth point on a leaf's + or - face layer (x, y or z = 7 or 0 mod 8).
        if (k % 4 == 0) {
            const int a = k / 4 % 3;
            p[a] = std::floor(p[a] / 8.0) * 8.0 + (k % 8 == 0 ? 7.0 : 0.0) + u(rng);
            ++faces;
        }
        double f0, fm[3], fp[3];
        m.stencil(p, f0, fm, fp);
        worst = std::max(worst, std::abs(f0 - refSample(acc, p, invVs)));
        for (int a = 0; a < 3; ++a) {
            Vec3d q = p;
            q[a] -= 1.0;
            worst = std::max(worst, std::abs(fm[a] - refSample(acc, q, invVs)));
            q[a] += 2.0;
            worst = std::max(worst, std::abs(fp[a] - refSample(acc, q, invVs)));
        }
    }
    CHECK(faces == 5000);
    // Float lerps of values within the band (3 voxels, or the background 3 voxels out).
    CHECK(worst < 2e-5);
    CHECK(worst > 0.0); // the float rounding shows: the comparison is not with itself
}

} // namespace

TEST_CASE("render march: the gathered float stencil equals seven trilinear samples") {
    SUBCASE("sphere, float") { compareStencil<float>(makeGrid(Sphere{Vec3d(0.3, -0.2, 0.1), 12.0}, 0.5, Encoding::Float), 5); }
    SUBCASE("torus, fp8") { compareStencil<nanovdb::Fp8>(makeGrid(Torus{Vec3d(0.0), 10.0, 3.0}, 0.5, Encoding::Fp8), 6); }
    SUBCASE("thin plate, float") {
        compareStencil<float>(makeGrid(Box{Vec3d(0.0), Vec3d(40, 40, 1.2), Vec3d(20, 10, 0)}, 1.0, Encoding::Float), 7);
    }
}

TEST_CASE("render march: two interleaved marches give each ray's own march, bit for bit") {
    for (int g = 0; g < 2; ++g) {
        CAPTURE(g);
        const NanoHandle h = g == 0 ? makeGrid(Sphere{Vec3d(0.3, -0.2, 0.1), 12.0}, 0.5, Encoding::Float)
                                    : makeGrid(Box{Vec3d(0.0), Vec3d(40, 40, 1.2), Vec3d(20, 10, 0)}, 1.0, Encoding::Float);
        const MarchSetup<float> s(h);
        const detail::Marcher<float>& single = s.m;
        const detail::Marcher<float> paired(s.grid, s.accel, 0.0);
        const Vec3d &lo = s.lo, &hi = s.hi;
        std::mt19937 rng(11 + g);
        std::uniform_real_distribution<double> u(0.0, 1.0);
        int hits = 0, pairs = 0;
        for (int k = 0; k < 3000; ++k) {
            Vec3d o[2], d[2];
            double t0[2], t1[2];
            bool ok = true;
            for (int i = 0; i < 2; ++i) {
                Vec3d target;
                for (int a = 0; a < 3; ++a) {
                    o[i][a] = lo[a] - 20.0 + (hi[a] - lo[a] + 40.0) * u(rng);
                    target[a] = lo[a] + (hi[a] - lo[a]) * (0.3 + 0.4 * u(rng));
                }
                if (k % 5 == 0) o[i] = (lo + hi) * 0.5 + Vec3d(u(rng), u(rng), u(rng)); // inside the object
                d[i] = target - o[i];
                if (d[i].length() < 1e-3) { ok = false; break; }
                d[i] = d[i] / d[i].length() * s.invVs;
                ok = ok && detail::clipBox(o[i], d[i], lo, hi, t0[i], t1[i]);
            }
            if (!ok) continue;
            ++pairs;
            detail::MarchHit ref[2], got[2];
            bool refHit[2], gotHit[2];
            for (int i = 0; i < 2; ++i) refHit[i] = single.march(o[i], d[i], t0[i], t1[i], 0, ref[i]);
            paired.marchN<2>(2, o, d, t0, t1, got, gotHit);
            for (int i = 0; i < 2; ++i) {
                REQUIRE(gotHit[i] == refHit[i]);
                if (!refHit[i]) continue;
                ++hits;
                CHECK(got[i].t == ref[i].t);
                CHECK(got[i].ijk == ref[i].ijk);
                CHECK(got[i].fromSign == ref[i].fromSign);
            }
        }
        CHECK(pairs > 1000);
        CHECK(hits > pairs / 2);
    }
}
