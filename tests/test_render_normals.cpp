// Normal estimators (paper Figure 5) and irregularity detection (paper section 4).
#include "render/renderer.h"

#include "cli/build.h"
#include "vdbio/scene_file.h"

#include <doctest/doctest.h>

#include <cmath>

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
    CHECK(mWith < 0.7 * mWithout); // measured: 17.2 deg central, 10.8 deg with the fallback
    CHECK(with.stats.objects[0].irregular > 0);
    CHECK(with.stats.objects[0].irregular == without.stats.objects[0].irregular);
    CHECK(flaggedFar == 0);           // flat faces away from edges are regular
    CHECK(sumFar / nFar < 0.01);      // and exact there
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
