#include "cli/build.h"

#include "vdbio/vdb_file.h"

#include "core/base/errors.h"
#include "core/levelset/error_metrics.h"
#include "core/levelset/nano.h"
#include "core/levelset/narrowband.h"

#include <chrono>
#include <sstream>

namespace dmap {
namespace {

double secondsSince(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

BuiltObject baseObject(const SceneObject& o, const BuildOptions& opt) {
    BuiltObject b;
    b.name = o.name;
    b.halfWidth = opt.halfWidth ? *opt.halfWidth : o.halfWidth;
    b.encoding = opt.encoding ? *opt.encoding : o.encoding;
    return b;
}

BuiltObject buildAnalytic(const SceneObject& o, const ShapeParams& shape, const BuildOptions& opt) {
    const auto t0 = std::chrono::steady_clock::now();
    BuiltObject b = baseObject(o, opt);
    b.exact.emplace(shape);
    b.voxelSize = resolveVoxelSize(o, opt, b.exact->bounds());
    b.sourceDescription = b.exact->describe();
    BandStats st;
    b.grid = sampleNarrowBand(*b.exact, b.voxelSize, b.halfWidth, opt.threaded, &st,
                              b.encoding == Encoding::Half);
    if (b.encoding == Encoding::Float || b.encoding == Encoding::Half) {
        // The sampler compared every stored active value with the exact distance.
        b.extra["error"] = {{"max_abs_voxels", st.maxErrorVoxels},
                            {"mean_abs_voxels", st.meanErrorVoxels},
                            {"samples", st.activeVoxels}};
    }
    b.grid->setName(b.name);
    if (st.insideVoxels == 0) {
        std::ostringstream s;
        s << "object \"" << b.name << "\" (" << b.sourceDescription
          << ") contains no voxel centre at voxel size " << b.voxelSize
          << ", so its grid is empty; use a voxel size smaller than the shape";
        b.warnings.push_back(s.str());
    }
    addStage(b, "distance", secondsSince(t0));
    b.seconds = secondsSince(t0);
    return b;
}

BuiltObject buildFromVdb(const SceneObject& o, const VdbSource& src, const BuildOptions& opt) {
    const auto t0 = std::chrono::steady_clock::now();
    BuiltObject b = baseObject(o, opt);
    openvdb::FloatGrid::Ptr found;
    for (const auto& g : readVdb(src.path)) {
        auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (!fg) continue;
        if (src.grid.empty() ? fg->getGridClass() == openvdb::GRID_LEVEL_SET : fg->getName() == src.grid) {
            found = fg;
            break;
        }
    }
    if (!found) {
        std::string names;
        for (const auto& g : readVdb(src.path)) names += (names.empty() ? "" : ", ") + g->getName() + " (" + g->valueType() + ")";
        throw UserError(src.path.string() + ": no " +
                        (src.grid.empty() ? std::string("float level-set grid") : "float grid named \"" + src.grid + "\"") +
                        "; grids in the file: " + (names.empty() ? "none" : names));
    }
    if (const std::string bad = describeNonFinite(*found); !bad.empty())
        throw UserError(nonFiniteMessage(src.path.string(), found->getName(), bad));
    if (!found->hasUniformVoxels())
        throw UserError(src.path.string() + ": grid \"" + found->getName() + "\" has non-uniform voxels; dmap needs uniform voxels");
    b.grid = found;
    b.grid->setName(b.name);
    b.voxelSize = found->voxelSize()[0];
    b.halfWidth = found->background() / b.voxelSize;
    b.sourceDescription = "vdb " + src.path.filename().string();
    if (src.reference) b.reference.emplace(*src.reference);
    else if (const std::string ref = referenceMetadata(*found); !ref.empty())
        b.reference.emplace(parseShapeJson(ref, src.path.string() + ": grid \"" + found->getName() + "\" metadata " + kReferenceMeta));
    if (b.reference) { // the stored values against the shape's exact distance
        const AnalyticSdf sdf = *b.reference;
        b.measureStored = [sdf](const openvdb::FloatGrid& g) {
            const ErrorStats e = measureGridError(g, Encoding::Float, [&sdf](const Vec3d& p) { return sdf.distance(p); });
            return nlohmann::json{{"max_abs_voxels", e.maxAbsVoxels}, {"mean_abs_voxels", e.meanAbsVoxels}, {"samples", e.samples},
                                  {"reference", "the exact distance of " + sdf.describe()}};
        };
        b.extra["error"] = b.measureStored(*b.grid);
    }
    addStage(b, "load", secondsSince(t0));
    b.seconds = secondsSince(t0);
    return b;
}

} // namespace

namespace {
StageListener& listener() {
    static StageListener l;
    return l;
}
} // namespace

void setStageListener(StageListener l) { listener() = std::move(l); }

void addStage(BuiltObject& b, const std::string& stage, double seconds) {
    b.stages.emplace_back(stage, seconds);
    if (listener()) listener()(b.name, stage, seconds);
}

double resolveVoxelSize(const SceneObject& o, const BuildOptions& opt, const BBoxd& bounds) {
    if (opt.voxelSize) return *opt.voxelSize;
    if (opt.resolution) {
        const Vec3d ext = bounds.extents();
        const double longest = std::max(ext[0], std::max(ext[1], ext[2]));
        if (!(longest > 0)) throw UserError("--resolution needs an object with a non-empty bounding box");
        return longest / double(*opt.resolution);
    }
    return o.voxelSize;
}

namespace {

/// The input a builder's message should name: the source's file, or the object.
std::string sourceName(const SceneObject& o) {
    if (auto* m = std::get_if<MeshSource>(&o.source)) return m->path.string();
    if (auto* m = std::get_if<MaskSource>(&o.source)) return m->path.string();
    if (auto* v = std::get_if<VdbSource>(&o.source)) return v->path.string();
    return "object \"" + o.name + "\"";
}

} // namespace

std::vector<BuiltObject> buildObject(const SceneObject& o, const BuildOptions& opt) {
    try {
        if (auto shape = analyticShape(o.source)) return {buildAnalytic(o, *shape, opt)};
        if (auto* m = std::get_if<MeshSource>(&o.source)) return buildMeshObject(o, *m, opt);
        if (auto* m = std::get_if<MaskSource>(&o.source)) return buildMaskObject(o, *m, opt);
        return {buildFromVdb(o, std::get<VdbSource>(o.source), opt)};
    } catch (const UserError& e) {
        // Messages from the libraries that do not name the input get it in front.
        const std::string name = sourceName(o), what = e.what();
        if (what.find(name) != std::string::npos) throw;
        const std::string text = name + ": " + what;
        if (dynamic_cast<const ResourceError*>(&e)) throw ResourceError(text);
        throw UserError(text);
    }
}

} // namespace dmap
