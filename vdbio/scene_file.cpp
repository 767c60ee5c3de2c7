#include "vdbio/scene_file.h"

#include "core/base/errors.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <set>
#include <sstream>

namespace dmap {
namespace {

using json = nlohmann::json;

/// Input iterator that records the furthest character the JSON lexer has read,
/// so the parse callback can tell on which line each key and value ends.
struct TrackingIt {
    using iterator_category = std::input_iterator_tag;
    using value_type = char;
    using difference_type = std::ptrdiff_t;
    using pointer = const char*;
    using reference = const char&;
    const char* p = nullptr;
    const char** furthest = nullptr;
    reference operator*() const { return *p; }
    TrackingIt& operator++() {
        ++p;
        if (p > *furthest) *furthest = p;
        return *this;
    }
    bool operator==(const TrackingIt& o) const { return p == o.p; }
    bool operator!=(const TrackingIt& o) const { return p != o.p; }
};

/// JSON pointer -> line of that key or value in the text.
using LineMap = std::map<std::string, int>;

/// Deepest nesting a scene file may have (valid scenes nest at most 8 levels).
constexpr size_t kMaxNesting = 32;

json parseWithLines(const std::string& text, const std::string& name, LineMap& lines) {
    const char* begin = text.data();
    const char* furthest = begin;
    // Lines counted incrementally: the lexer only moves forward, so each character is
    // counted once and parsing stays linear in the text.
    const char* counted = begin;
    int countedLine = 1;
    auto lineAt = [&](const char* pos) {
        pos = std::min(pos, begin + text.size());
        if (pos < counted) return 1 + int(std::count(begin, pos, '\n'));
        countedLine += int(std::count(counted, pos, '\n'));
        counted = pos;
        return countedLine;
    };
    struct Frame {
        bool array;
        int index;
        std::string path;
        std::string key;
    };
    std::vector<Frame> stack;
    std::string lastKey; // pointer of the last key read, to place lexer errors
    auto childPath = [&](const Frame& f) {
        return f.path + "/" + (f.array ? std::to_string(f.index) : f.key);
    };
    auto cb = [&](int, json::parse_event_t ev, json& parsed) -> bool {
        // The lexer has read one character past the token that caused the event.
        const int line = lineAt(furthest - 1);
        switch (ev) {
        case json::parse_event_t::key:
            stack.back().key = parsed.get<std::string>();
            lastKey = childPath(stack.back());
            lines[lastKey] = line;
            break;
        case json::parse_event_t::object_start:
        case json::parse_event_t::array_start: {
            std::string path;
            if (!stack.empty()) {
                path = childPath(stack.back());
                if (stack.back().array) lines[path] = line, ++stack.back().index;
            }
            if (stack.size() >= kMaxNesting)
                throw UserError(name + ": " + (path.empty() ? std::string("/") : path) + " (line " + std::to_string(line) +
                                "): arrays and objects nested deeper than " + std::to_string(kMaxNesting) +
                                " levels; scenes nest at most 8 levels (docs/scene-format.md)");
            stack.push_back({ev == json::parse_event_t::array_start, 0, path, ""});
            break;
        }
        case json::parse_event_t::object_end:
        case json::parse_event_t::array_end:
            stack.pop_back();
            break;
        case json::parse_event_t::value:
            if (!stack.empty() && stack.back().array) {
                lines[childPath(stack.back())] = line;
                ++stack.back().index;
            }
            break;
        }
        return true;
    };
    try {
        TrackingIt first{begin, &furthest}, last{begin + text.size(), &furthest};
        return json::parse(first, last, cb);
    } catch (const json::parse_error& e) {
        throw UserError(name + ": not valid JSON (line " + std::to_string(lineAt(furthest)) +
                        (lastKey.empty() ? std::string() : ", after key " + lastKey) + "): " + e.what());
    } catch (const json::out_of_range& e) { // e.g. a number beyond double range
        throw UserError(name + ": " + (lastKey.empty() ? std::string("/") : lastKey) + " (line " +
                        std::to_string(lineAt(furthest)) + "): a number is out of range (" + e.what() +
                        "); numbers must be finite doubles");
    }
}

/// A JSON node with its pointer, for checked access and precise messages.
class Node {
public:
    Node(const json& j, std::string ptr, const std::string& file, const LineMap& lines)
        : mJ(j), mPtr(std::move(ptr)), mFile(file), mLines(lines) {}

    const json& j() const { return mJ; }
    const std::string& ptr() const { return mPtr; }
    std::string where() const {
        std::string s = mFile + ": " + (mPtr.empty() ? "/" : mPtr);
        auto it = mLines.find(mPtr);
        if (it != mLines.end()) s += " (line " + std::to_string(it->second) + ")";
        return s;
    }
    [[noreturn]] void fail(const std::string& problem) const { throw UserError(where() + ": " + problem); }

    bool has(const char* key) const { return mJ.contains(key); }
    Node child(const std::string& key) const {
        return Node(mJ.at(key), mPtr + "/" + key, mFile, mLines);
    }
    Node at(size_t i) const { return Node(mJ.at(i), mPtr + "/" + std::to_string(i), mFile, mLines); }

    void requireObject(const std::set<std::string>& allowed) const {
        if (!mJ.is_object()) fail("expected an object");
        for (auto it = mJ.begin(); it != mJ.end(); ++it) {
            if (!allowed.count(it.key())) {
                std::string valid;
                for (const auto& k : allowed) valid += (valid.empty() ? "" : ", ") + k;
                child(it.key()).fail("unknown key \"" + it.key() + "\"; valid keys here: " + valid);
            }
        }
    }

    double number(double lo, double hi, bool loOpen = false, const char* range = nullptr) const {
        if (!mJ.is_number()) fail("expected a number, got " + std::string(mJ.type_name()));
        const double v = mJ.get<double>();
        const bool ok = std::isfinite(v) && (loOpen ? v > lo : v >= lo) && v <= hi;
        if (!ok) {
            std::ostringstream s;
            s << "value " << v << " is out of range; valid: ";
            if (range) s << range;
            else s << (loOpen ? "(" : "[") << lo << ", " << hi << "]";
            fail(s.str());
        }
        return v;
    }
    int integer(int lo, int hi) const {
        if (!mJ.is_number_integer()) fail("expected an integer, got " + std::string(mJ.type_name()));
        const long long v = mJ.get<long long>();
        if (v < lo || v > hi) {
            fail("value " + std::to_string(v) + " is out of range; valid: integers in [" +
                 std::to_string(lo) + ", " + std::to_string(hi) + "]");
        }
        return int(v);
    }
    std::string string(const std::set<std::string>& allowed = {}) const {
        if (!mJ.is_string()) fail("expected a string, got " + std::string(mJ.type_name()));
        std::string v = mJ.get<std::string>();
        if (!allowed.empty() && !allowed.count(v)) {
            std::string valid;
            for (const auto& k : allowed) valid += (valid.empty() ? "" : ", ") + k;
            fail("\"" + v + "\" is not valid; valid: " + valid);
        }
        return v;
    }
    Vec3d vec3(double lo = -1e300, double hi = 1e300) const {
        if (!mJ.is_array() || mJ.size() != 3) fail("expected an array of 3 numbers");
        Vec3d v;
        for (size_t i = 0; i < 3; ++i) v[int(i)] = at(i).number(lo, hi);
        return v;
    }

private:
    const json& mJ;
    std::string mPtr;
    const std::string& mFile;
    const LineMap& mLines;
};

Vec3d vec3Finite(const Node& n) { return n.vec3(-1e300, 1e300); }

ObjectSource parseSource(const Node& n, const std::filesystem::path& base) {
    n.requireObject({"sphere", "torus", "box", "tetrahedron", "mesh", "mask", "vdb"});
    if (n.j().size() != 1)
        n.fail("a source has exactly one of: sphere, torus, box, tetrahedron, mesh, mask, vdb");
    const std::string kind = n.j().begin().key();
    const Node s = n.child(kind);
    auto path = [&](const Node& p) { return base / std::filesystem::path(p.string()); };
    if (kind == "sphere") {
        s.requireObject({"center", "radius"});
        Sphere sp;
        if (s.has("center")) sp.center = vec3Finite(s.child("center"));
        if (!s.has("radius")) s.fail("sphere needs \"radius\" (world units, > 0)");
        sp.radius = s.child("radius").number(0, 1e300, true, "a number > 0 (world units)");
        return sp;
    }
    if (kind == "torus") {
        s.requireObject({"center", "major_radius", "minor_radius", "axis"});
        Torus t;
        if (s.has("center")) t.center = vec3Finite(s.child("center"));
        if (!s.has("major_radius") || !s.has("minor_radius"))
            s.fail("torus needs \"major_radius\" and \"minor_radius\" (world units, 0 < minor < major)");
        t.majorRadius = s.child("major_radius").number(0, 1e300, true, "a number > 0 (world units)");
        t.minorRadius = s.child("minor_radius").number(0, 1e300, true, "a number > 0 (world units)");
        if (!(t.minorRadius < t.majorRadius))
            s.child("minor_radius").fail("minor_radius must be smaller than major_radius (a ring torus)");
        if (s.has("axis")) {
            t.axis = vec3Finite(s.child("axis"));
            if (t.axis.length() == 0) s.child("axis").fail("axis must be a non-zero vector");
        }
        return t;
    }
    if (kind == "box") {
        s.requireObject({"center", "size", "rotation_deg"});
        Box b;
        if (s.has("center")) b.center = vec3Finite(s.child("center"));
        if (!s.has("size")) s.fail("box needs \"size\" (full edge lengths, world units, each > 0)");
        const Node sz = s.child("size");
        if (sz.j().is_number()) b.size = Vec3d(sz.number(0, 1e300, true, "a number > 0"));
        else {
            if (!sz.j().is_array() || sz.j().size() != 3) sz.fail("expected a number or 3 numbers > 0");
            for (size_t i = 0; i < 3; ++i) b.size[int(i)] = sz.at(i).number(0, 1e300, true, "a number > 0");
        }
        if (s.has("rotation_deg")) b.rotationDeg = s.child("rotation_deg").vec3(-1e6, 1e6);
        return b;
    }
    if (kind == "tetrahedron") {
        s.requireObject({"center", "edge", "rotation_deg"});
        Tetrahedron t;
        if (s.has("center")) t.center = vec3Finite(s.child("center"));
        if (!s.has("edge")) s.fail("tetrahedron needs \"edge\" (world units, > 0)");
        t.edge = s.child("edge").number(0, 1e300, true, "a number > 0 (world units)");
        if (s.has("rotation_deg")) t.rotationDeg = s.child("rotation_deg").vec3(-1e6, 1e6);
        return t;
    }
    if (kind == "mesh") {
        s.requireObject({"path", "sign", "engine", "up_axis"});
        MeshSource m;
        if (!s.has("path")) s.fail("mesh needs \"path\" (relative to the scene file)");
        m.path = path(s.child("path"));
        if (s.has("sign")) m.sign = s.child("sign").string({"auto", "flood", "winding", "unsigned"});
        if (s.has("engine")) m.engine = s.child("engine").string({"dmap", "openvdb"});
        if (s.has("up_axis")) m.upAxis = s.child("up_axis").string({"y", "z"});
        return m;
    }
    // An analytic shape the file's surface approximates: errors are measured against it.
    auto reference = [&](const Node& r) -> ShapeParams {
        auto shape = analyticShape(parseSource(r, base));
        if (!shape) r.fail("a reference is an analytic shape: one of sphere, torus, box, tetrahedron");
        return *shape;
    };
    if (kind == "mask") {
        s.requireObject({"path", "label", "labels", "threshold", "method", "iterations", "reference"});
        MaskSource m;
        if (!s.has("path")) s.fail("mask needs \"path\" (relative to the scene file)");
        m.path = path(s.child("path"));
        int selectors = int(s.has("label")) + int(s.has("labels")) + int(s.has("threshold"));
        if (selectors > 1) s.fail("give at most one of label, labels, threshold");
        if (s.has("label")) m.labels = {s.child("label").integer(0, 1 << 30)};
        if (s.has("labels")) {
            const Node l = s.child("labels");
            if (l.j().is_string()) {
                l.string({"all"});
                m.allLabels = true;
            } else {
                if (!l.j().is_array() || l.j().empty()) l.fail("expected \"all\" or an array of label numbers");
                for (size_t i = 0; i < l.j().size(); ++i) m.labels.push_back(l.at(i).integer(0, 1 << 30));
            }
        }
        if (s.has("threshold")) m.threshold = s.child("threshold").number(-1e300, 1e300);
        if (s.has("method")) m.method = s.child("method").string({maskMethods().begin(), maskMethods().end()});
        if (s.has("iterations")) m.iterations = s.child("iterations").integer(0, 1000000);
        if (s.has("reference")) m.reference = reference(s.child("reference"));
        return m;
    }
    s.requireObject({"path", "grid", "reference"});
    VdbSource v;
    if (!s.has("path")) s.fail("vdb needs \"path\" (relative to the scene file)");
    v.path = path(s.child("path"));
    if (s.has("grid")) v.grid = s.child("grid").string();
    if (s.has("reference")) v.reference = reference(s.child("reference"));
    return v;
}

Material parseMaterial(const Node& n) {
    n.requireObject({"color", "opacity", "ambient", "diffuse", "specular", "shininess"});
    Material m;
    if (n.has("color")) m.color = n.child("color").vec3(0.0, 1.0);
    if (n.has("opacity")) m.opacity = n.child("opacity").number(0.0, 1.0, true, "(0, 1]");
    if (n.has("ambient")) m.ambient = n.child("ambient").number(0.0, 1.0);
    if (n.has("diffuse")) m.diffuse = n.child("diffuse").number(0.0, 1.0);
    if (n.has("specular")) m.specular = n.child("specular").number(0.0, 1.0);
    if (n.has("shininess")) m.shininess = n.child("shininess").number(0.0, 10000.0);
    return m;
}

NormalsSpec parseNormals(const Node& n) {
    NormalsSpec s;
    if (n.j().is_string()) {
        const std::string k = n.string({"distance", "binary"});
        s.kind = k == "distance" ? NormalsSpec::Kind::Distance : NormalsSpec::Kind::Binary;
        return s;
    }
    if (!n.j().is_object()) n.fail("expected \"distance\", \"binary\" or {\"gaussian\": 7|13|19}");
    n.requireObject({"gaussian"});
    if (!n.has("gaussian")) n.fail("expected {\"gaussian\": 7|13|19}");
    const Node g = n.child("gaussian");
    const int size = g.integer(3, 99);
    if (size != 7 && size != 13 && size != 19) g.fail("gaussian support must be 7, 13 or 19 voxels");
    s.kind = NormalsSpec::Kind::Gaussian;
    s.gaussianSize = size;
    return s;
}

Interpolation parseInterpolation(const Node& n) {
    return n.string({"linear", "catmull-rom"}) == "catmull-rom" ? Interpolation::CatmullRom : Interpolation::Linear;
}

/// A key's "frame": an integer, greater than the previous key's.
int keyFrame(const Node& key, std::optional<int>& previous) {
    if (!key.has("frame")) key.fail("a key needs a \"frame\" (an integer)");
    const Node f = key.child("frame");
    const int frame = f.integer(-1000000000, 1000000000);
    if (previous && frame <= *previous)
        f.fail("key frames must increase; this key's frame " + std::to_string(frame) + " follows frame " +
               std::to_string(*previous));
    previous = frame;
    return frame;
}

/// The keys array of `n` (at least one key), each through `parse`.
template <class Parse>
void forEachKey(const Node& n, Parse&& parse) {
    const Node keys = n.child("keys");
    if (!keys.j().is_array() || keys.j().empty()) keys.fail("expected a non-empty array of keys");
    std::optional<int> previous;
    for (size_t i = 0; i < keys.j().size(); ++i) {
        const Node k = keys.at(i);
        if (!k.j().is_object()) k.fail("expected an object (a key)");
        parse(k, keyFrame(k, previous));
    }
}

ObjectMotion parseMotion(const Node& n) {
    n.requireObject({"keys", "interpolation", "pivot"});
    ObjectMotion m;
    if (!n.has("keys")) n.fail("a motion needs \"keys\": [{\"frame\": F, \"translate\": [x, y, z], \"rotation_deg\": [x, y, z]}, ...]");
    forEachKey(n, [&](const Node& k, int frame) {
        k.requireObject({"frame", "translate", "rotation_deg"});
        MotionKey key;
        key.frame = frame;
        if (k.has("translate")) key.translate = vec3Finite(k.child("translate"));
        if (k.has("rotation_deg")) key.rotationDeg = k.child("rotation_deg").vec3(-1e6, 1e6);
        m.keys.push_back(key);
    });
    if (n.has("interpolation")) m.interpolation = parseInterpolation(n.child("interpolation"));
    if (n.has("pivot")) m.pivot = vec3Finite(n.child("pivot"));
    return m;
}

CameraOrbit parseOrbit(const Node& n) {
    n.requireObject({"center", "axis", "radius", "elevation_deg", "start_deg", "degrees"});
    CameraOrbit o;
    if (n.has("center")) o.center = vec3Finite(n.child("center"));
    if (n.has("axis")) {
        o.axis = vec3Finite(n.child("axis"));
        if (!(o.axis.length() > 0)) n.child("axis").fail("axis must be a non-zero vector");
    }
    if (!n.has("radius")) n.fail("an orbit needs a \"radius\" (world units, > 0)");
    o.radius = n.child("radius").number(0, 1e300, true, "a number > 0 (world units)");
    if (n.has("elevation_deg")) o.elevationDeg = n.child("elevation_deg").number(-89.9, 89.9, false, "[-89.9, 89.9] degrees");
    if (n.has("start_deg")) o.startDeg = n.child("start_deg").number(-1e6, 1e6);
    if (n.has("degrees")) o.degrees = n.child("degrees").number(-1e6, 1e6);
    return o;
}

void parseCameraKeys(const Node& n, CameraSpec& c) {
    forEachKey(n, [&](const Node& k, int frame) {
        k.requireObject({"frame", "eye", "look_at", "up", "fov"});
        CameraKey key;
        key.frame = frame;
        if (k.has("eye")) key.eye = vec3Finite(k.child("eye"));
        if (k.has("look_at")) key.lookAt = vec3Finite(k.child("look_at"));
        if (k.has("up")) {
            key.up = vec3Finite(k.child("up"));
            if (key.up->length() == 0) k.child("up").fail("up must be a non-zero vector");
        }
        if (k.has("fov")) key.fovDeg = k.child("fov").number(0.0, 179.0, true, "(0, 179] degrees");
        c.keys.push_back(key);
    });
}

FrameRange parseFrameRange(const Node& n) {
    n.requireObject({"start", "end", "step"});
    FrameRange r;
    if (!n.has("start") || !n.has("end")) n.fail("frames need \"start\" and \"end\" (integers, start <= end)");
    r.start = n.child("start").integer(-1000000000, 1000000000);
    r.end = n.child("end").integer(-1000000000, 1000000000);
    if (n.has("step")) r.step = n.child("step").integer(1, 1000000000);
    if (r.end < r.start)
        n.child("end").fail("the frame range " + std::to_string(r.start) + ".." + std::to_string(r.end) +
                            " is reversed; end must be >= start");
    return r;
}

SceneObject parseObject(const Node& n, const std::filesystem::path& base, size_t index) {
    n.requireObject({"name", "source", "voxel_size", "half_width", "encoding", "material", "normals", "motion"});
    SceneObject o;
    o.name = index == 0 ? "surface" : "surface_" + std::to_string(index);
    if (n.has("name")) {
        o.name = n.child("name").string();
        if (o.name.empty() || o.name.size() > 255) n.child("name").fail("a name must have 1 to 255 characters");
        if (o.name == "density")
            n.child("name").fail("\"density\" marks fog volumes in Blender and Houdini; choose another name");
    }
    if (!n.has("source")) n.fail("an object needs a \"source\" (sphere, torus, box, tetrahedron, mesh, mask or vdb)");
    o.source = parseSource(n.child("source"), base);
    if (n.has("voxel_size")) {
        o.voxelSize = n.child("voxel_size").number(0, 1e300, true, "a number > 0 (world units)");
        o.voxelSizeSet = true;
    }
    if (n.has("half_width")) {
        o.halfWidth = n.child("half_width").number(0.5, 256.0, false, "[0.5, 256] voxels");
        o.halfWidthSet = true;
    }
    if (n.has("encoding")) {
        o.encoding = parseEncoding(n.child("encoding").string({"float", "half", "fp16", "fp8"}));
        o.encodingSet = true;
    }
    if (n.has("material")) o.material = parseMaterial(n.child("material"));
    if (n.has("normals")) o.normals = parseNormals(n.child("normals"));
    if (n.has("motion")) o.motion = parseMotion(n.child("motion"));
    return o;
}

CameraSpec parseCamera(const Node& n) {
    n.requireObject({"projection", "eye", "look_at", "up", "fov", "width", "orbit", "keys", "interpolation"});
    CameraSpec c;
    if (n.has("projection")) c.orthographic = n.child("projection").string({"perspective", "orthographic"}) == "orthographic";
    if (n.has("eye")) c.eye = vec3Finite(n.child("eye"));
    if (n.has("look_at")) c.lookAt = vec3Finite(n.child("look_at"));
    if (n.has("up")) {
        c.up = vec3Finite(n.child("up"));
        if (c.up.length() == 0) n.child("up").fail("up must be a non-zero vector");
    }
    if (n.has("fov")) c.fovDeg = n.child("fov").number(0.0, 179.0, true, "(0, 179] degrees");
    if (n.has("width")) c.width = n.child("width").number(0, 1e300, true, "a number > 0 (world units)");
    if (c.eye && c.lookAt && (*c.eye - *c.lookAt).length() == 0) n.fail("eye and look_at must differ");
    if (n.has("orbit") && n.has("keys")) n.fail("a camera has an \"orbit\" or \"keys\", not both");
    if (n.has("orbit")) {
        if (n.has("eye") || n.has("look_at")) n.fail("an orbiting camera takes its eye and look_at from the orbit; remove them");
        c.orbit = parseOrbit(n.child("orbit"));
    }
    if (n.has("keys")) parseCameraKeys(n, c);
    if (n.has("interpolation")) {
        if (!n.has("keys")) n.child("interpolation").fail("interpolation applies to camera \"keys\" only");
        c.interpolation = parseInterpolation(n.child("interpolation"));
    }
    return c;
}

} // namespace

Scene parseSceneText(const std::string& text, const std::filesystem::path& base, const std::string& name) {
    LineMap lines;
    const json doc = parseWithLines(text, name, lines);
    const Node root(doc, "", name, lines);
    root.requireObject({"objects", "camera", "lights", "image", "frames"});
    Scene scene;
    if (root.has("objects")) {
        const Node objs = root.child("objects");
        if (!objs.j().is_array()) objs.fail("expected an array of objects");
        std::set<std::string> names;
        for (size_t i = 0; i < objs.j().size(); ++i) {
            scene.objects.push_back(parseObject(objs.at(i), base, i));
            if (!names.insert(scene.objects.back().name).second)
                objs.at(i).fail("object name \"" + scene.objects.back().name +
                                "\" is used twice; grid names must be unique");
        }
    }
    if (root.has("camera")) scene.camera = parseCamera(root.child("camera"));
    if (root.has("frames")) scene.frames = parseFrameRange(root.child("frames"));
    if (root.has("lights")) {
        const Node ls = root.child("lights");
        if (!ls.j().is_array()) ls.fail("expected an array of lights");
        if (ls.j().size() > 16) ls.fail("at most 16 lights");
        for (size_t i = 0; i < ls.j().size(); ++i) {
            const Node l = ls.at(i);
            l.requireObject({"direction", "color"});
            LightSpec spec;
            if (l.has("direction")) {
                spec.direction = vec3Finite(l.child("direction"));
                if (spec.direction.length() == 0) l.child("direction").fail("direction must be a non-zero vector");
            }
            if (l.has("color")) spec.color = l.child("color").vec3(0.0, 1000.0);
            scene.lights.push_back(spec);
        }
    }
    if (root.has("image")) {
        const Node im = root.child("image");
        im.requireObject({"width", "height", "samples", "background"});
        if (im.has("width")) scene.image.width = im.child("width").integer(1, 16384);
        if (im.has("height")) scene.image.height = im.child("height").integer(1, 16384);
        if (im.has("samples")) scene.image.samples = im.child("samples").integer(1, 4096);
        if (im.has("background")) {
            const Node b = im.child("background");
            if (!b.j().is_array() || b.j().size() != 4) b.fail("expected 4 numbers (r, g, b, a)");
            for (size_t i = 0; i < 4; ++i) scene.image.background[i] = b.at(i).number(0.0, 1e6);
        }
    }
    return scene;
}

std::string shapeJson(const ShapeParams& shape) {
    auto v = [](const Vec3d& x) { return json::array({x[0], x[1], x[2]}); };
    json j;
    if (auto* p = std::get_if<Sphere>(&shape)) j["sphere"] = {{"center", v(p->center)}, {"radius", p->radius}};
    else if (auto* t = std::get_if<Torus>(&shape))
        j["torus"] = {{"center", v(t->center)}, {"major_radius", t->majorRadius}, {"minor_radius", t->minorRadius}, {"axis", v(t->axis)}};
    else if (auto* b = std::get_if<Box>(&shape))
        j["box"] = {{"center", v(b->center)}, {"size", v(b->size)}, {"rotation_deg", v(b->rotationDeg)}};
    else if (auto* h = std::get_if<Tetrahedron>(&shape))
        j["tetrahedron"] = {{"center", v(h->center)}, {"edge", h->edge}, {"rotation_deg", v(h->rotationDeg)}};
    return j.dump(); // doubles printed round-trip exact
}

ShapeParams parseShapeJson(const std::string& text, const std::string& displayName) {
    LineMap lines;
    const json doc = parseWithLines(text, displayName, lines);
    const Node root(doc, "", displayName, lines);
    auto shape = analyticShape(parseSource(root, {}));
    if (!shape) root.fail("expected an analytic shape: one of sphere, torus, box, tetrahedron");
    return *shape;
}

Scene parseSceneFile(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    if (!in) throw UserError(file.string() + ": cannot open the scene file");
    std::ostringstream ss;
    ss << in.rdbuf();
    Scene s = parseSceneText(ss.str(), file.parent_path(), file.string());
    s.file = file;
    return s;
}

} // namespace dmap
