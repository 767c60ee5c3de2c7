// Normal estimators (paper Figure 5) and irregularity detection (paper section 4).
#include "render/renderer.h"
#include "render/growth_search.h"

#include "cli/build.h"
#include "vdbio/scene_file.h"

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <functional>
#include <vector>
#include <cstdio>
#include <openvdb/tools/Interpolation.h>

using namespace dmap;

namespace {

struct Loaded {
    Scene scene;
    std::vector<RenderObject> objects;
};

Loaded loadScene(const std::string& file, const BuildOptions& opt = BuildOptions{}) {
    Loaded l;
    l.scene = parseSceneFile(std::string(DMAP_SCENES_DIR) + "/" + file);
    for (const auto& so : l.scene.objects)
        for (auto& b : buildObject(so, opt)) l.objects.push_back(prepareObject(b, so));
    return l;
}

/// The off-axis cube of fig4_cube.json (edge 30 voxels, rotated 45, 45, 0), built
/// and framed as the scene frames it, 256 x 256.
struct CubeShot {
    Box box{Vec3d(32, 32, 32), Vec3d(30), Vec3d(45, 45, 0)};
    std::vector<RenderObject> objects;
    Camera cam;
    openvdb::FloatGrid::Ptr grid;
    CubeShot() {
        SceneObject so;
        so.name = "cube";
        so.source = box;
        auto built = buildObject(so, BuildOptions{});
        grid = built[0].grid;
        objects.push_back(prepareObject(built[0], so));
        CameraSpec cs;
        cs.eye = Vec3d(32, 32, 150);
        cs.lookAt = Vec3d(32, 32, 32);
        cs.fovDeg = 32;
        cam = makeCamera(cs, 256, 256, BBoxd());
    }
    /// Distance (voxels) from a surface point to the nearest edge: the second
    /// smallest gap to a face plane (the smallest is ~0 on the face).
    double edgeDistance(const Vec3d& hit) const {
        const Vec3d local = rotationXYZ(box.rotationDeg).transpose() * (hit - box.center);
        double gaps[3];
        for (int a = 0; a < 3; ++a) gaps[a] = 0.5 * box.size[a] - std::abs(local[a]);
        std::sort(gaps, gaps + 3);
        return gaps[1];
    }
};

double meanError(const RenderResult& r, const std::string& name) {
    for (const auto& o : r.stats.objects)
        if (o.name == name) return o.normalErrorDeg.mean;
    FAIL("no object " << name);
    return 0.0;
}

} // namespace

TEST_CASE("Figure 5: radius-30 sphere errors order distance < gaussian 19 < 13 < 7 < binary") {
    const Loaded l = loadScene("fig5_r30.json");
    REQUIRE(l.objects.size() == 5);
    const Camera cam = makeCamera(*l.scene.camera, 640, 128, sceneBounds(l.objects));
    const auto r = render(l.objects, cam, RenderSettings{});
    for (const auto& o : r.stats.objects) CHECK_MESSAGE(o.hits > 5000, o.name);
    const double d = meanError(r, "distance"), g19 = meanError(r, "gaussian19"), g13 = meanError(r, "gaussian13"),
                 g7 = meanError(r, "gaussian7"), b = meanError(r, "binary");
    MESSAGE("mean normal error deg: distance " << d << ", g19 " << g19 << ", g13 " << g13 << ", g7 " << g7 << ", binary " << b);
    CHECK(d < g19);
    CHECK(g19 < g13);
    CHECK(g13 < g7);
    CHECK(g7 < b);
    CHECK(d < 0.05);  // the distance map's normals are nearly exact on a smooth sphere
    CHECK(b > 5.0);   // the binary mask's staircase
}

TEST_CASE("Figure 5: the extra fields exist only for objects that ask for them") {
    const Loaded l = loadScene("fig5_r3.json");
    for (const auto& o : l.objects) CHECK((o.normalField != nullptr) == (o.name != "distance"));
}

TEST_CASE("irregular hits on the off-axis cube: flagged near edges, fallback lowers the edge error") {
    const CubeShot shot;
    const std::vector<RenderObject>& objs = shot.objects;
    const Camera& cam = shot.cam;
    RenderSettings s;
    s.aov.depth = s.aov.error = s.aov.irregular = true;
    const auto with = render(objs, cam, s);
    s.irregularFallback = false;
    const auto without = render(objs, cam, s);
    double sumWith = 0, sumWithout = 0, sumFar = 0;
    long nEdge = 0, nFar = 0, flaggedFar = 0;
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) {
            const size_t p = size_t(y) * 256 + x;
            if (with.image.rgba[4 * p + 3] == 0.0f) continue;
            const Vec3d hit = cam.ray(x + 0.5, y + 0.5)(with.image.depth[p]);
            const double edgeDistance = shot.edgeDistance(hit); // voxels (voxel size 1)
            if (edgeDistance < 1.5) {
                ++nEdge;
                sumWith += with.image.error[p];
                sumWithout += without.image.error[p];
            } else if (edgeDistance > 3.0) {
                ++nFar;
                sumFar += with.image.error[p];
                flaggedFar += with.image.irregular[p] > 0.0f;
            }
        }
    REQUIRE(nEdge > 200);
    const double mWith = sumWith / nEdge, mWithout = sumWithout / nEdge;
    MESSAGE("edge pixels " << nEdge << ": mean normal error " << mWithout << " deg central, " << mWith << " deg with fallback; "
            "irregular fraction " << double(with.stats.objects[0].irregular) / with.stats.objects[0].hits);
    CHECK(mWith <= 5.0); // issue 18: measured 17.2 deg central, 4.84 deg with the fallback (10.8 with the former one)
    CHECK(with.stats.objects[0].irregular > 0);
    CHECK(with.stats.objects[0].irregular == without.stats.objects[0].irregular);
    CHECK(flaggedFar == 0);           // flat faces away from edges are regular
    CHECK(sumFar / nFar < 0.01);      // and exact there
}

TEST_CASE("the fallback leaves small spheres as central differences have them (radius 1.5 to 30)") {
    // Spheres of radius 1.5 and 2 voxels are mostly flagged irregular (their
    // curvature is at the voxel scale), but the fallback must not make them worse.
    // Also in narrower bands, where the probes are shortened (2.5, 2) or the fallback
    // is off (1.5: below the stencil's own half-width).
    for (const char* scene : {"fig1a_sphere_r30.json", "fig1b_sphere_r3.json", "fig1c_sphere_r2.json", "fig1d_sphere_r1_5.json"})
      for (const double hw : {3.0, 2.5, 2.0, 1.5}) {
        CAPTURE(scene);
        CAPTURE(hw);
        BuildOptions opt;
        opt.halfWidth = hw;
        Loaded l = loadScene(scene, opt);
        const Camera cam = makeCamera(l.scene.camera.value_or(CameraSpec{}), 256, 256, sceneBounds(l.objects));
        RenderSettings s;
        const auto with = render(l.objects, cam, s);
        s.irregularFallback = false;
        const auto without = render(l.objects, cam, s);
        const std::string name = l.objects[0].name;
        CHECK(meanError(with, name) <= meanError(without, name));
        CHECK(with.stats.objects[0].hits > 1000);
    }
}

TEST_CASE("smooth spheres raise no irregular flags") {
    SceneObject so;
    so.source = Sphere{Vec3d(0), 3.0};
    auto built = buildObject(so, BuildOptions{});
    std::vector<RenderObject> objs;
    objs.push_back(prepareObject(built[0], so));
    CameraSpec cs;
    cs.eye = Vec3d(2, 3, 12);
    cs.lookAt = Vec3d(0);
    const auto r = render(objs, makeCamera(cs, 96, 96, BBoxd()), RenderSettings{});
    CHECK(r.stats.objects[0].hits > 1000);
    CHECK(r.stats.objects[0].irregular == 0);
}

namespace {

/// The estimators of docs/rendering.md's "How it was found" table at the first hits
/// of a render, the stored grid sampled with OpenVDB's trilinear sampler: mean angle
/// to the exact normal (degrees) over the hits `select` keeps, printed as one row.
void probeEstimators(const char* label, const openvdb::FloatGrid& grid, const AnalyticSdf& sdf, const Camera& cam,
                     const RenderResult& r, int w, int h, const std::function<bool(const Vec3d&)>& select) {
    const openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> smp(grid);
    auto ang = [](const Vec3d& a, const Vec3d& b) {
        const double c = std::max(-1.0, std::min(1.0, a.unit().dot(b.unit())));
        return std::acos(c) * 180 / M_PI;
    };
    const double vs = grid.voxelSize()[0];
    enum { Central, Oracle, Former, Smoother, SmootherIrr, Kink, Linear, Growth, N };
    double sum[N] = {};
    long n = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const size_t p = size_t(y) * w + x;
            if (r.image.rgba[4 * p + 3] == 0.0f) continue;
            const Vec3d hit = cam.ray(x + 0.5, y + 0.5)(r.image.depth[p]);
            if (!select(hit)) continue;
            const Vec3d nx = sdf.normal(hit);
            auto f = [&](const Vec3d& d) { return smp.wsSample(hit + d * vs) / vs; };
            const double f0 = f(Vec3d(0.0));
            double fm[3], fp[3], fm2[3], fp2[3];
            for (int a = 0; a < 3; ++a) {
                Vec3d e(0.0);
                e[a] = 1.0;
                fp[a] = f(e); fm[a] = f(-e); fp2[a] = f(e * 2.0); fm2[a] = f(-e * 2.0);
            }
            const Vec3d g(0.5 * (fp[0] - fm[0]), 0.5 * (fp[1] - fm[1]), 0.5 * (fp[2] - fm[2]));
            const bool irregular = std::abs(g.length() - 1.0) > 0.1;
            std::vector<Vec3d> combos;
            double oracle = 1e9, formerDev = 1e9;
            Vec3d former = g;
            for (int m = 0; m < 8; ++m) {
                Vec3d c;
                for (int a = 0; a < 3; ++a) c[a] = (m >> a) & 1 ? fp[a] - f0 : f0 - fm[a];
                combos.push_back(c);
                oracle = std::min(oracle, ang(c, nx));
                const double dv = std::abs(c.length() - 1.0);
                if (dv < formerDev) { formerDev = dv; former = c; }
            }
            // Per axis the smoother side (smaller 2-voxel second difference); a kink: one
            // side's second difference < 0.02 and the other's > 0.1.
            Vec3d smoother, side;
            bool kink = false;
            for (int a = 0; a < 3; ++a) {
                const double kf = std::abs(fp2[a] - 2 * fp[a] + f0), kb = std::abs(fm2[a] - 2 * fm[a] + f0);
                smoother[a] = kf < kb ? fp[a] - f0 : f0 - fm[a];
                side[a] = kf < kb ? 1.0 : -1.0;
                kink |= std::max(kf, kb) > 0.1 && std::min(kf, kb) < 0.02;
            }
            // Its octant linear to 0.02 voxel: the 2-voxel and diagonal samples as it predicts.
            double res = std::abs(f(side) - (f0 + side.dot(smoother)));
            for (int a = 0; a < 3; ++a) res = std::max(res, std::abs((side[a] > 0 ? fp2[a] : fm2[a]) - (f0 + 2.0 * side[a] * smoother[a])));
            // The renderer's fallback with margin 0.04: fastest growth over 2 voxels, refined.
            auto growth = [&](const Vec3d& c) { return f(c.unit() * 2.0); };
            Vec3d best = g;
            double bestGrowth = growth(g) + 0.04;
            combos.push_back(smoother);
            for (const Vec3d& c : combos)
                if (c.length() > 0.0 && growth(c) > bestGrowth) { bestGrowth = growth(c); best = c; }
            const Vec3d nd = best == g ? g.unit() : refineFastestGrowth(best.unit(), bestGrowth, growth);
            ++n;
            sum[Central] += ang(g, nx);
            sum[Oracle] += oracle;
            sum[Former] += irregular && formerDev <= 0.02 ? ang(former, nx) : ang(g, nx);
            sum[Smoother] += ang(smoother, nx);
            sum[SmootherIrr] += irregular ? ang(smoother, nx) : ang(g, nx);
            sum[Kink] += kink ? ang(smoother, nx) : ang(g, nx);
            sum[Linear] += res < 0.02 ? ang(smoother, nx) : ang(g, nx);
            sum[Growth] += irregular ? ang(nd, nx) : ang(g, nx);
        }
    std::printf("%-20s %6ld hits: central %.2f | oracle %.2f | former %.2f | smoother %.2f, on irregular %.2f | "
                "at kinks %.2f | in linear octants %.2f | growth 0.04 %.2f\n",
                label, n, sum[Central] / n, sum[Oracle] / n, sum[Former] / n, sum[Smoother] / n, sum[SmootherIrr] / n,
                sum[Kink] / n, sum[Linear] / n, sum[Growth] / n);
}

} // namespace

TEST_CASE("edge normal probe" * doctest::skip()) {
    {
        const CubeShot shot;
        RenderSettings s;
        s.aov.depth = true;
        const auto r = render(shot.objects, shot.cam, s);
        auto edge = [&](double lo, double hi) {
            return [&shot, lo, hi](const Vec3d& hit) {
                const double e = shot.edgeDistance(hit);
                return e >= lo && e < hi;
            };
        };
        const AnalyticSdf sdf(shot.box);
        probeEstimators("cube edges < 1.5", *shot.grid, sdf, shot.cam, r, 256, 256, edge(0, 1.5));
        probeEstimators("cube 1.5-3", *shot.grid, sdf, shot.cam, r, 256, 256, edge(1.5, 3));
    }
    for (double rad : {1.5, 2.0, 3.0, 30.0}) {
        SceneObject so;
        so.name = "s";
        const Sphere sp{Vec3d(0.31, 0.17, -0.23), rad};
        so.source = sp;
        auto built = buildObject(so, BuildOptions{});
        std::vector<RenderObject> objs;
        objs.push_back(prepareObject(built[0], so));
        CameraSpec cs;
        cs.eye = Vec3d(0.6, 1.1, 4.0) * rad;
        cs.lookAt = Vec3d(0.0);
        const Camera cam = makeCamera(cs, 128, 128, BBoxd());
        RenderSettings s;
        s.aov.depth = true;
        const auto r = render(objs, cam, s);
        const std::string label = "sphere r " + std::to_string(rad).substr(0, 4);
        probeEstimators(label.c_str(), *built[0].grid, AnalyticSdf(sp), cam, r, 128, 128, [](const Vec3d&) { return true; });
    }
}
