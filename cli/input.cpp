#include "cli/commands.h"

#include "core/base/errors.h"
#include "vdbio/atomic_file.h"

#include <algorithm>
#include <fstream>
#include <iostream>
#include <sstream>

namespace dmap::cli {
namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

/// Extension with a trailing ".gz" kept: "x.ply.gz" -> ".ply.gz".
std::string fullExtension(const std::filesystem::path& p) {
    std::string ext = lower(p.extension().string());
    if (ext == ".gz") ext = lower(p.stem().extension().string()) + ext;
    return ext;
}

std::vector<std::string> splitList(const std::string& s) { return splitOn(s, ','); }

double parseNumber(const std::string& s, const std::string& flag) {
    try {
        size_t n = 0;
        const double v = std::stod(s, &n);
        if (n == s.size()) return v;
    } catch (const std::exception&) {
    }
    throw UserError(flag + ": \"" + s + "\" is not a number");
}

/// Sets member of every source of type S in the scene to value; a flag that finds
/// no such source is refused (UserError naming the flag and the file).
template <class S>
void overrideSources(Scene& scene, std::string S::*member, const std::string& value, const char* flag, const char* kind,
                     const std::filesystem::path& input) {
    bool any = false;
    for (SceneObject& o : scene.objects)
        if (auto* s = std::get_if<S>(&o.source)) {
            s->*member = value;
            any = true;
        }
    if (!any) throw UserError(std::string(flag) + " applies to " + kind + " sources; " + input.string() + " has none");
}

} // namespace

InputKind inputKind(const std::filesystem::path& p) {
    const std::string ext = fullExtension(p);
    if (ext == ".json") return InputKind::Scene;
    if (ext == ".vdb" || ext == ".nvdb") return InputKind::Grid;
    for (const char* m : {".obj", ".ply", ".stl", ".off", ".om"})
        if (ext == m || ext == std::string(m) + ".gz") return InputKind::Mesh;
    for (const char* m : {".nii", ".nii.gz", ".nrrd", ".nhdr", ".raw", ".raw.gz"})
        if (ext == m) return InputKind::Mask;
    throw UserError(p.string() + ": unknown input type \"" + ext +
                    "\"; valid: scene .json, grid .vdb/.nvdb, mesh .obj/.ply/.stl/.off/.om (optionally .gz), "
                    "mask .nii/.nii.gz/.nrrd/.nhdr/.raw");
}

Scene sceneForInput(const std::filesystem::path& input, const InputFlags& f) {
    const InputKind kind = inputKind(input);
    const auto& methods = maskMethods();
    if (!f.method.empty() && std::find(methods.begin(), methods.end(), f.method) == methods.end())
        throw UserError("--method \"" + f.method + "\" is unknown; valid: " + maskMethodList());
    if (!f.upAxis.empty() && f.upAxis != "y" && f.upAxis != "z")
        throw UserError("--up-axis \"" + f.upAxis + "\" is unknown; valid: y (the file's axes), z (Blender's Z-up)");
    if (!f.upAxis.empty() && kind != InputKind::Scene && kind != InputKind::Mesh)
        throw UserError("--up-axis applies to meshes; " + input.string() + " is not a mesh or a scene");
    if (kind == InputKind::Scene) {
        Scene scene = parseSceneFile(input);
        // The flags win over the scene's sources of their kind, as the other overrides do.
        if (!f.upAxis.empty()) overrideSources(scene, &MeshSource::upAxis, f.upAxis, "--up-axis", "mesh", input);
        if (!f.method.empty()) overrideSources(scene, &MaskSource::method, f.method, "--method", "mask", input);
        return scene;
    }
    std::error_code ec;
    if (!std::filesystem::is_regular_file(input, ec)) throw UserError(input.string() + ": no such file");
    Scene scene;
    SceneObject o;
    o.name = "surface";
    if (kind == InputKind::Grid) {
        VdbSource v;
        v.path = input;
        v.everyGrid = true;
        v.grids = f.grids;
        v.iso = f.iso;
        o.source = v;
    } else if (kind == InputKind::Mesh) {
        const std::vector<std::string> valid{"auto", "flood", "winding", "unsigned"};
        if (std::find(valid.begin(), valid.end(), f.sign) == valid.end())
            throw UserError("--sign \"" + f.sign + "\" is unknown; valid: auto, flood, winding, unsigned");
        if (f.meshEngine != "dmap" && f.meshEngine != "openvdb")
            throw UserError("--mesh-engine \"" + f.meshEngine + "\" is unknown; valid: dmap, openvdb");
        o.source = MeshSource{input, f.sign, f.meshEngine, f.upAxis.empty() ? "y" : f.upAxis};
    } else {
        MaskSource m;
        m.path = input;
        if (!f.method.empty()) m.method = f.method;
        m.iterations = f.iterations;
        if (f.label) m.labels = {*f.label};
        if (!f.labels.empty()) {
            if (f.label) throw UserError("give either --label or --labels, not both");
            if (f.labels == "all") m.allLabels = true;
            else
                for (const auto& s : splitList(f.labels)) {
                    const double v = parseNumber(s, "--labels");
                    if (v != double(int(v)) || v < 0) throw UserError("--labels: \"" + s + "\" is not a label number (integer >= 0)");
                    m.labels.push_back(int(v));
                }
        }
        m.threshold = f.threshold;
        if (!f.dims.empty()) {
            const auto d = splitList(f.dims);
            if (d.size() != 3) throw UserError("--dims needs X,Y,Z (three voxel counts)");
            for (int i = 0; i < 3; ++i) {
                const double v = parseNumber(d[size_t(i)], "--dims");
                if (v < 1 || v > 1e6 || v != double(int(v))) throw UserError("--dims: \"" + d[size_t(i)] + "\" must be an integer in [1, 1000000]");
                m.rawDims[size_t(i)] = int(v);
            }
        }
        if (!f.spacing.empty()) {
            const auto s = splitList(f.spacing);
            if (s.size() != 3) throw UserError("--spacing needs SX,SY,SZ (three positive numbers)");
            for (int i = 0; i < 3; ++i) {
                m.rawSpacing[i] = parseNumber(s[size_t(i)], "--spacing");
                if (!(m.rawSpacing[i] > 0) || !std::isfinite(m.rawSpacing[i])) throw UserError("--spacing: values must be finite and > 0");
            }
        }
        m.rawType = f.type;
        o.source = m;
    }
    scene.objects.push_back(o);
    return scene;
}

void writeJsonReport(const std::filesystem::path& path, const nlohmann::json& report) {
    const std::string text = report.dump(2) + "\n";
    if (path == "-") {
        std::cout << text;
        return;
    }
    AtomicFile out(path);
    {
        std::ofstream os(out.tempPath());
        os << text;
        if (!os) throw UserError(path.string() + ": cannot write the report");
    }
    out.commit();
}

std::vector<std::filesystem::path> inputFiles(const std::filesystem::path& input, const Scene& scene) {
    std::vector<std::filesystem::path> files{input};
    for (const SceneObject& o : scene.objects) {
        if (auto* m = std::get_if<MeshSource>(&o.source)) files.push_back(m->path);
        if (auto* m = std::get_if<MaskSource>(&o.source)) files.push_back(m->path);
        if (auto* v = std::get_if<VdbSource>(&o.source)) files.push_back(v->path);
    }
    return files;
}

std::vector<std::string> splitOn(const std::string& s, char sep) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, sep)) out.push_back(item);
    return out;
}

nlohmann::json readJsonFile(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw UserError(path.string() + ": cannot open");
    try {
        return nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
        throw UserError(path.string() + ": not valid JSON: " + e.what());
    }
}

void warn(const std::string& message) { std::cerr << "dmap: warning: " << message << "\n"; }

} // namespace dmap::cli
