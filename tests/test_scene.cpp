// Scene parsing: defaults, every source, and errors that name key, place and range.
#include "core/base/errors.h"
#include "vdbio/scene_file.h"

#include <doctest/doctest.h>

using namespace dmap;

namespace {
Scene parse(const std::string& text) { return parseSceneText(text, "/base", "s.json"); }

std::string errorOf(const std::string& text) {
    try {
        parse(text);
    } catch (const UserError& e) {
        return e.what();
    }
    return "";
}
} // namespace

TEST_CASE("the scene-format.md example parses with its values and defaults elsewhere") {
    const Scene s = parse(R"({
  "objects": [
    { "name": "ball",
      "source": { "sphere": { "center": [32, 32, 32], "radius": 30 } },
      "voxel_size": 1.0, "half_width": 3, "encoding": "float",
      "material": { "color": [0.9, 0.8, 0.7], "opacity": 1.0,
                    "ambient": 0.1, "diffuse": 0.7, "specular": 0.4, "shininess": 40 },
      "normals": "distance" }
  ],
  "camera": { "eye": [32, 32, 160], "look_at": [32, 32, 32], "fov": 30 },
  "lights": [ { "direction": [-1, -1, -1], "color": [1, 1, 1] } ],
  "image":  { "width": 512, "height": 512, "samples": 1, "background": [0, 0, 0, 0] }
})");
    REQUIRE(s.objects.size() == 1);
    const auto& o = s.objects[0];
    CHECK(o.name == "ball");
    CHECK(std::get<Sphere>(o.source).radius == 30.0);
    CHECK(o.voxelSizeSet);
    CHECK(s.camera->eye->z() == 160.0);
    CHECK(s.lights.size() == 1);
    CHECK(s.image.width == 512);

    const Scene d = parse(R"({"objects": [{"source": {"torus": {"major_radius": 5, "minor_radius": 1}}}]})");
    CHECK(d.objects[0].name == "surface");
    CHECK(d.objects[0].halfWidth == 3.0);
    CHECK(!d.objects[0].voxelSizeSet);
    CHECK((d.objects[0].encoding == Encoding::Float));
    CHECK((std::get<Torus>(d.objects[0].source).axis == Vec3d(0, 1, 0)));
    CHECK(!d.camera);
    CHECK(d.lights.empty());
}

TEST_CASE("every source kind and normals form") {
    const Scene s = parse(R"({"objects": [
      {"name": "a", "source": {"box": {"size": [1, 2, 3], "rotation_deg": [45, 45, 0]}}, "normals": {"gaussian": 13}},
      {"name": "b", "source": {"tetrahedron": {"edge": 30}}, "normals": "binary"},
      {"name": "c", "source": {"mesh": {"path": "m/bunny.ply", "sign": "winding"}}},
      {"name": "d", "source": {"mask": {"path": "brain.nii.gz", "labels": "all", "method": "edt"}}},
      {"name": "e", "source": {"vdb": {"path": "x.vdb", "grid": "ls"}}}]})");
    CHECK((std::get<Box>(s.objects[0].source).size == Vec3d(1, 2, 3)));
    CHECK((s.objects[0].normals.kind == NormalsSpec::Kind::Gaussian));
    CHECK(s.objects[0].normals.gaussianSize == 13);
    CHECK((s.objects[1].normals.kind == NormalsSpec::Kind::Binary));
    CHECK(std::get<MeshSource>(s.objects[2].source).path == std::filesystem::path("/base/m/bunny.ply"));
    CHECK(std::get<MaskSource>(s.objects[3].source).allLabels);
    CHECK(std::get<VdbSource>(s.objects[4].source).grid == "ls");
    CHECK(!analyticShape(s.objects[2].source));
    CHECK(analyticShape(s.objects[0].source));
}

TEST_CASE("line numbers stay right deep into a long file; nesting is bounded") {
    // 200,000 array lines before the bad key: its line is counted once, incrementally.
    std::string text = "{\"lights\": [\n";
    for (int i = 0; i < 200000; ++i) text += "0,\n";
    text += "0],\n\"objects\": [{\"source\": {\"sphere\": {\"radius\": -1}}}]}";
    const std::string late = errorOf(text);
    CHECK(late.find("/objects/0/source/sphere/radius (line 200003)") != std::string::npos);
    // 200,000 nested arrays: refused at depth 32 with the line, not parsed.
    const std::string deep = errorOf(std::string(200000, '[') + std::string(200000, ']'));
    CHECK(deep.find("nested deeper than 32 levels") != std::string::npos);
    CHECK(deep.find("line 1") != std::string::npos);
    // A reference is an analytic source; another kind is refused.
    CHECK(errorOf(R"({"objects": [{"source": {"mask": {"path": "m.nii", "reference": {"mesh": {"path": "a.obj"}}}}}]})")
              .find("a reference is an analytic shape") != std::string::npos);
}

TEST_CASE("a reference shape and its JSON round trip exactly") {
    const Scene s = parseSceneText(R"({"objects": [
      {"name": "m", "source": {"mask": {"path": "m.nii", "reference": {"torus": {"center": [0.1, 0.2, 0.3], "major_radius": 5, "minor_radius": 1.25, "axis": [0, 0, 1]}}}}},
      {"name": "v", "source": {"vdb": {"path": "x.vdb", "reference": {"box": {"size": [1, 2, 3], "rotation_deg": [10, 20, 30]}}}}}]})",
                                   "/base", "s.json");
    const auto& ref = std::get<MaskSource>(s.objects[0].source).reference;
    REQUIRE(ref);
    const Torus& t = std::get<Torus>(*ref);
    CHECK(t.center == Vec3d(0.1, 0.2, 0.3));
    CHECK(t.minorRadius == 1.25);
    REQUIRE(std::get<VdbSource>(s.objects[1].source).reference);
    for (const ShapeParams& shape : {*ref, *std::get<VdbSource>(s.objects[1].source).reference}) {
        const ShapeParams back = parseShapeJson(shapeJson(shape), "meta");
        const AnalyticSdf a(shape), b(back);
        for (const Vec3d& p : {Vec3d(0.3, -0.7, 1.1), Vec3d(4.9, 0.1, 0.2)}) CHECK(a.distance(p) == b.distance(p)); // bit for bit
        CHECK(shapeJson(back) == shapeJson(shape));
    }
    CHECK_THROWS_WITH_AS(parseShapeJson(R"({"vdb": {"path": "x.vdb"}})", "meta"), doctest::Contains("analytic shape"), UserError);
}

TEST_CASE("errors name the key, its JSON pointer and line, and the valid range") {
    const std::string unknown = errorOf("{\n \"objects\": [\n  {\"source\": {\"sphere\": {\"raduis\": 3}}}\n ]\n}");
    CHECK(unknown.find("s.json") != std::string::npos);
    CHECK(unknown.find("raduis") != std::string::npos);
    CHECK(unknown.find("/objects/0/source/sphere/raduis") != std::string::npos);
    CHECK(unknown.find("line 3") != std::string::npos);
    CHECK(unknown.find("valid keys here: center, radius") != std::string::npos);

    const std::string neg = errorOf("{\"objects\": [{\"source\": {\"sphere\": {\n\"radius\": -2}}}]}");
    CHECK(neg.find("/objects/0/source/sphere/radius (line 2)") != std::string::npos);
    CHECK(neg.find("> 0") != std::string::npos);

    CHECK(errorOf(R"({"objects": [{"source": {"sphere": {"radius": 1}}, "voxel_size": 0}]})").find("voxel_size") != std::string::npos);
    CHECK(errorOf(R"({"objects": [{"source": {"sphere": {"radius": "big"}}}]})").find("expected a number") != std::string::npos);
    CHECK(errorOf(R"({"objects": [{"source": {"sphere": {"radius": 1}}, "half_width": 0.1}]})").find("[0.5, 256]") != std::string::npos);
    CHECK(errorOf(R"({"objects": [{"source": {"sphere": {"radius": 1}}, "normals": {"gaussian": 8}}]})").find("7, 13 or 19") != std::string::npos);
    CHECK(errorOf(R"({"objects": [{"source": {"sphere": {"radius": 1}, "box": {"size": 1}}}]})").find("exactly one") != std::string::npos);
    CHECK(errorOf(R"({"objects": [{"source": {"sphere": {"radius": 1}}}, {"source": {"sphere": {"radius": 2}}, "name": "surface"}]})").find("used twice") != std::string::npos);
    CHECK(errorOf(R"({"objects": [{"name": "density", "source": {"sphere": {"radius": 1}}}]})").find("fog") != std::string::npos);
    CHECK(errorOf(R"({"objects": [], "camera": {"fov": 200}})").find("(0, 179]") != std::string::npos);
    CHECK(errorOf(R"({"objects": [], "cameras": {}})").find("unknown key \"cameras\"") != std::string::npos);
    CHECK(errorOf("{\"objects\": [,]}").find("not valid JSON") != std::string::npos);
    CHECK(errorOf(R"({"objects": [{"source": {"sphere": {"radius": NaN}}}]})").find("not valid JSON") != std::string::npos);
}
