// Normal estimators (paper Figure 5) and irregularity detection (paper section 4).
#include "render/renderer.h"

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

Loaded loadScene(const std::string& file) {
    Loaded l;
    l.scene = parseSceneFile(std::string(DMAP_SCENES_DIR) + "/" + file);
    for (const auto& so : l.scene.objects)
        for (auto& b : buildObject(so, BuildOptions{})) l.objects.push_back(prepareObject(b, so));
    return l;
}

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
    SceneObject so;
    so.name = "cube";
    const Box box{Vec3d(32, 32, 32), Vec3d(30), Vec3d(45, 45, 0)};
    so.source = box;
    auto built = buildObject(so, BuildOptions{});
    std::vector<RenderObject> objs;
    objs.push_back(prepareObject(built[0], so));
    CameraSpec cs;
    cs.eye = Vec3d(32, 32, 150);
    cs.lookAt = Vec3d(32, 32, 32);
    cs.fovDeg = 32;
    const Camera cam = makeCamera(cs, 256, 256, BBoxd());
    RenderSettings s;
    s.aov.depth = s.aov.error = s.aov.irregular = true;
    const auto with = render(objs, cam, s);
    s.irregularFallback = false;
    const auto without = render(objs, cam, s);
    const Mat3d rot = rotationXYZ(box.rotationDeg);
    double sumWith = 0, sumWithout = 0, sumFar = 0;
    long nEdge = 0, nFar = 0, flaggedFar = 0;
    for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) {
            const size_t p = size_t(y) * 256 + x;
            if (with.image.rgba[4 * p + 3] == 0.0f) continue;
            const Vec3d hit = cam.ray(x + 0.5, y + 0.5)(with.image.depth[p]);
            const Vec3d local = rot.transpose() * (hit - box.center);
            double gaps[3];
            for (int a = 0; a < 3; ++a) gaps[a] = 15.0 - std::abs(local[a]);
            std::sort(gaps, gaps + 3);
            const double edgeDistance = gaps[1]; // voxels (voxel size 1); gaps[0] ~ 0 on the face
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
    for (const char* scene : {"fig1a_sphere_r30.json", "fig1b_sphere_r3.json", "fig1c_sphere_r2.json", "fig1d_sphere_r1_5.json"}) {
        CAPTURE(scene);
        Loaded l = loadScene(scene);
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
double kKinkHi = 0.1, kKinkLo = 0.02, kGrowT = 2.0, kGrowMargin = 0.02, kGrowMargin2 = 0.05;
/// Normal estimators on the hits of a render: mean angle to the exact normal.
void probeEstimators(const char* label, const openvdb::FloatGrid& grid, const AnalyticSdf& sdf, const Camera& cam,
                     const RenderResult& r, int w, int h, const std::function<bool(const Vec3d&)>& select) {
    const openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> smp(grid);
    auto ang = [](const Vec3d& a, const Vec3d& b) {
        const double c = std::max(-1.0, std::min(1.0, a.unit().dot(b.unit())));
        return std::acos(c) * 180 / M_PI;
    };
    const double vs = grid.voxelSize()[0];
    double sum[8] = {}, extra[8] = {};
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
            double best = 1e9, bestDev = 1e9;
            Vec3d selA = g;
            for (int m = 0; m < 8; ++m) {
                Vec3d c;
                for (int a = 0; a < 3; ++a) c[a] = (m >> a) & 1 ? fp[a] - f0 : f0 - fm[a];
                best = std::min(best, ang(c, nx));
                const double dv = std::abs(c.length() - 1.0);
                if (dv < bestDev) { bestDev = dv; selA = c; }
            }
            Vec3d selE, selG;
            bool anyKink = false;
            for (int a = 0; a < 3; ++a) {
                const double kf = std::abs(fp2[a] - 2 * fp[a] + f0), kb = std::abs(fm2[a] - 2 * fm[a] + f0);
                const double fw = fp[a] - f0, bw = f0 - fm[a];
                selE[a] = kf < kb ? fw : bw;
                const bool kink = std::max(kf, kb) > kKinkHi && std::min(kf, kb) < kKinkLo;
                anyKink |= kink;
                selG[a] = kink ? (kf < kb ? fw : bw) : g[a];
            }
            ++n;
            sum[0] += ang(g, nx);
            sum[1] += best;
            sum[2] += irregular && bestDev <= 0.02 ? ang(selA, nx) : ang(g, nx);
            sum[3] += ang(selE, nx);
            sum[4] += irregular ? ang(selE, nx) : ang(g, nx);
            sum[5] += ang(selG, nx);
            {
                // L: E where its octant is linear: the value at the octant's diagonal and 2-step samples as c predicts
                Vec3d sgn;
                for (int a = 0; a < 3; ++a) {
                    const double kf = std::abs(fp2[a] - 2 * fp[a] + f0), kb = std::abs(fm2[a] - 2 * fm[a] + f0);
                    sgn[a] = kf < kb ? 1.0 : -1.0;
                }
                double res = 0.0;
                for (int a = 0; a < 3; ++a) res = std::max(res, std::abs((sgn[a] > 0 ? fp2[a] : fm2[a]) - (f0 + 2.0 * sgn[a] * selE[a])));
                const Vec3d dgl(sgn[0], sgn[1], sgn[2]);
                res = std::max(res, std::abs(f(dgl) - (f0 + dgl.dot(selE))));
                sum[6] += res < kKinkLo ? ang(selE, nx) : ang(g, nx);
                const double de = std::abs(selE.length() - 1.0);
                for (int q = 0; q < 4; ++q) {
                    const double tol = q == 0 ? 0.01 : q == 1 ? 0.02 : q == 2 ? 0.05 : 0.1;
                    extra[q] += irregular && de < tol ? ang(selE, nx) : ang(g, nx);
                }
                sum[7] += res < kKinkLo;
                // M: of the candidates, the one along which the field grows fastest over t
                // voxels (a distance grows by at most t: equality along the normal).
                for (int q = 0; q < 2; ++q) {
                    const double t = kGrowT, margin = q == 0 ? kGrowMargin : kGrowMargin2;
                    std::vector<Vec3d> cands{g, selE};
                    for (int m = 0; m < 8; ++m) {
                        Vec3d cc;
                        for (int a = 0; a < 3; ++a) cc[a] = (m >> a) & 1 ? fp[a] - f0 : f0 - fm[a];
                        cands.push_back(cc);
                    }
                    Vec3d bestC = g;
                    double bestF = f(g.unit() * t) + margin; // central unless another grows clearly faster
                    for (const Vec3d& cc : cands) {
                        if (cc.length() == 0.0) continue;
                        const double fv = f(cc.unit() * t);
                        if (fv > bestF) { bestF = fv; bestC = cc; }
                    }
                    extra[4 + 2 * q] += ang(bestC, nx);
                    // refined: pattern search of the direction of fastest growth from the pick
                    Vec3d nd = bestC.unit();
                    double fb = f(nd * t);
                    for (double step : {8.0, 4.0, 2.0, 1.0, 0.5}) {
                        const double rad = step * M_PI / 180.0;
                        for (int it = 0; it < 4; ++it) {
                            Vec3d u1 = std::abs(nd[0]) < 0.9 ? Vec3d(1, 0, 0).cross(nd) : Vec3d(0, 1, 0).cross(nd);
                            u1.normalize();
                            const Vec3d u2 = nd.cross(u1);
                            bool moved = false;
                            for (const Vec3d& dir : {u1, -u1, u2, -u2}) {
                                const Vec3d c2 = (nd * std::cos(rad) + dir * std::sin(rad)).unit();
                                const double fv = f(c2 * t);
                                if (fv > fb) { fb = fv; nd = c2; moved = true; }
                            }
                            if (!moved) break;
                        }
                    }
                    const bool changed = !(bestC == g);
                    extra[5 + 2 * q] += irregular && changed ? ang(nd, nx) : irregular ? ang(bestC, nx) : ang(g, nx);
                }
            }
            (void)anyKink;
        }
    std::printf("%s: %ld hits: central %.2f oracle8 %.2f current %.2f E %.2f E|irr %.2f G %.2f L(linear octant?E:central) %.2f used %.3f\n", label, n,
                sum[0] / n, sum[1] / n, sum[2] / n, sum[3] / n, sum[4] / n, sum[5] / n, sum[6] / n, sum[7] / n);
    std::printf("   M(fastest growth) margin1 all %.2f irr+refine-if-changed %.2f; margin2 all %.2f irr+refine-if-changed %.2f\n", extra[4] / n, extra[5] / n, extra[6] / n, extra[7] / n);
}
} // namespace

TEST_CASE("edge normal probe" * doctest::skip()) {
  for (auto [t, m1, m2] : std::vector<std::array<double, 3>>{{2.0, 0.03, 0.04}, {2.0, 0.02, 0.05}}) {
    kGrowT = t; kGrowMargin = m1; kGrowMargin2 = m2;
    std::printf("growth t %.1f margins %.2f / %.2f\n", t, m1, m2);
    {
        SceneObject so;
        so.name = "cube";
        const Box box{Vec3d(32, 32, 32), Vec3d(30), Vec3d(45, 45, 0)};
        so.source = box;
        auto built = buildObject(so, BuildOptions{});
        std::vector<RenderObject> objs;
        objs.push_back(prepareObject(built[0], so));
        CameraSpec cs;
        cs.eye = Vec3d(32, 32, 150);
        cs.lookAt = Vec3d(32, 32, 32);
        cs.fovDeg = 32;
        const Camera cam = makeCamera(cs, 256, 256, BBoxd());
        RenderSettings s;
        s.aov.depth = true;
        const auto r = render(objs, cam, s);
        const Mat3d rot = rotationXYZ(box.rotationDeg);
        auto edge = [&](double lo, double hi) {
            return [&, lo, hi](const Vec3d& hit) {
                const Vec3d local = rot.transpose() * (hit - box.center);
                double gaps[3];
                for (int a = 0; a < 3; ++a) gaps[a] = 15.0 - std::abs(local[a]);
                std::sort(gaps, gaps + 3);
                return gaps[1] >= lo && gaps[1] < hi;
            };
        };
        probeEstimators("cube edges <1.5", *built[0].grid, AnalyticSdf(box), cam, r, 256, 256, edge(0, 1.5));
        probeEstimators("cube 1.5-3", *built[0].grid, AnalyticSdf(box), cam, r, 256, 256, edge(1.5, 3));
        probeEstimators("cube all", *built[0].grid, AnalyticSdf(box), cam, r, 256, 256, edge(0, 1e9));
    }
    for (double rad : {1.5, 2.0, 3.0, 10.0, 30.0}) {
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
        const std::string label = "sphere r" + std::to_string(rad);
        probeEstimators(label.c_str(), *built[0].grid, AnalyticSdf(sp), cam, r, 128, 128, [](const Vec3d&) { return true; });
    }
  }
}
