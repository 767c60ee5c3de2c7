#include "cli/build.h"

#include "vdbio/nvdb_file.h"
#include "vdbio/vdb_file.h"

#include "core/base/errors.h"
#include "core/levelset/error_metrics.h"
#include "core/levelset/nano.h"
#include "core/levelset/nano_band.h"
#include "core/levelset/narrowband.h"
#include "core/mesh/mesh_sdf.h"

#include <openvdb/tools/ChangeBackground.h>
#include <openvdb/tools/Prune.h>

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
    if (opt.nanoOutput && b.encoding != Encoding::Half) {
        // Straight into NanoVDB, leaf by leaf: no float grid is held (nano_band.h).
        ErrorStats stored;
        b.nano = sampleNarrowBandNano(*b.exact, b.voxelSize, b.halfWidth, b.encoding, b.name, opt.threaded, &st, &stored);
        b.storedError = stored;
    } else {
        b.grid = sampleNarrowBand(*b.exact, b.voxelSize, b.halfWidth, opt.threaded, &st, b.encoding == Encoding::Half);
        b.grid->setName(b.name);
    }
    if (b.grid && (b.encoding == Encoding::Float || b.encoding == Encoding::Half)) {
        // The sampler compared every stored active value with the exact distance.
        b.extra["error"] = {{"max_abs_voxels", st.maxErrorVoxels},
                            {"mean_abs_voxels", st.meanErrorVoxels},
                            {"samples", st.activeVoxels}};
    }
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

/// Every grid of a .vdb or .nvdb file; an .nvdb's grids (readNvdb admits only float,
/// Fp16 and Fp8 ones, with finite values) decoded to OpenVDB float grids.
openvdb::GridPtrVec readGridFile(const std::filesystem::path& path) {
    if (gridFileKind(path) == GridFileKind::Vdb) return readVdb(path);
    openvdb::GridPtrVec out;
    for (const auto& h : readNvdb(path)) {
        const auto* m = h.gridMetaData();
        openvdb::FloatGrid::Ptr g = fromNano(h);
        g->setName(m->shortGridName());
        g->setGridClass(m->gridClass() == nanovdb::GridClass::LevelSet ? openvdb::GRID_LEVEL_SET
                        : m->gridClass() == nanovdb::GridClass::FogVolume ? openvdb::GRID_FOG_VOLUME : openvdb::GRID_UNKNOWN);
        out.push_back(g);
    }
    return out;
}

std::string describeGrid(const openvdb::GridBase& g) {
    return "\"" + g.getName() + "\" (" + g.valueType() + ", " + openvdb::GridBase::gridClassToString(g.getGridClass()) + ")";
}

/// The grids of a file to convert: a scene's vdb source takes one (its "grid", else
/// the first float level set); a grid file given as the input takes every float level
/// set, or the --grid names, and with --iso fog volumes too. Anything not taken is a
/// warning; a named grid that cannot be taken is an error naming its class.
std::vector<openvdb::FloatGrid::Ptr> selectGrids(const VdbSource& src, const openvdb::GridPtrVec& all, std::vector<std::string>& notes) {
    std::string names;
    for (const auto& g : all) names += (names.empty() ? "" : ", ") + describeGrid(*g);
    auto usable = [&](const openvdb::GridBase::Ptr& g, bool named) -> openvdb::FloatGrid::Ptr {
        auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        const bool levelSet = fg && fg->getGridClass() == openvdb::GRID_LEVEL_SET;
        if (levelSet || (fg && src.iso)) return fg;
        if (named)
            throw UserError(src.path.string() + ": grid " + describeGrid(*g) + " is not a float level set; " +
                            (fg ? "give --iso VALUE to convert the surface where its values cross VALUE"
                                : "dmap converts float grids (level sets, or fog volumes with --iso)"));
        return nullptr;
    };
    std::vector<openvdb::FloatGrid::Ptr> out;
    if (!src.everyGrid) {
        for (const auto& g : all)
            if (src.grid.empty() ? bool(usable(g, false)) : g->getName() == src.grid) {
                out.push_back(usable(g, true));
                return out;
            }
    } else if (!src.grids.empty()) {
        for (const auto& name : src.grids) {
            auto it = std::find_if(all.begin(), all.end(), [&](const auto& g) { return g->getName() == name; });
            if (it == all.end()) throw UserError(src.path.string() + ": no grid named \"" + name + "\"; grids in the file: " + names);
            out.push_back(usable(*it, true));
        }
    } else {
        for (const auto& g : all)
            if (auto fg = usable(g, false)) out.push_back(fg);
    }
    if (out.empty())
        throw UserError(src.path.string() + ": no " +
                        (src.grid.empty() ? std::string("float level-set grid") : "grid named \"" + src.grid + "\"") +
                        "; grids in the file: " + (names.empty() ? "none" : names) +
                        (src.iso ? "" : " (fog volumes convert with --iso VALUE)"));
    if (src.everyGrid)
        for (const auto& g : all)
            if (std::find(out.begin(), out.end(), g) == out.end())
                notes.push_back(src.path.string() + ": grid " + describeGrid(*g) + " is not converted (" +
                                (src.grids.empty() ? "not a float level set; select grids with --grid, fog volumes with --iso)"
                                                   : "not selected by --grid)"));
    return out;
}

/// The stored values against a reference shape's exact distance, if the source or
/// the grid's dmap:reference metadata names one.
void referenceError(const VdbSource& src, const openvdb::FloatGrid& grid, BuiltObject& b) {
    if (src.reference) b.reference.emplace(*src.reference);
    else if (const std::string ref = referenceMetadata(grid); !ref.empty())
        b.reference.emplace(parseShapeJson(ref, src.path.string() + ": grid \"" + grid.getName() + "\" metadata " + kReferenceMeta));
    if (!b.reference) return;
    const AnalyticSdf sdf = *b.reference;
    b.measureStored = [sdf](const openvdb::FloatGrid& g) {
        const ErrorStats e = measureGridError(g, Encoding::Float, [&sdf](const Vec3d& p) { return sdf.distance(p); });
        return nlohmann::json{{"max_abs_voxels", e.maxAbsVoxels}, {"mean_abs_voxels", e.meanAbsVoxels}, {"samples", e.samples},
                              {"reference", "the exact distance of " + sdf.describe()}};
    };
    b.extra["error"] = b.measureStored(*b.grid);
}

/// --voxel-size / --resolution / --half-width (or --iso) on a grid file: the grid
/// rebuilt at the asked voxel size and width with OpenVDB's levelSetRebuild, the
/// change reported with its error against the input grid.
void resample(const VdbSource& src, const openvdb::FloatGrid::Ptr& in, const BuildOptions& opt, BuiltObject& b) {
    const double vs0 = in->voxelSize()[0], hw0 = in->getGridClass() == openvdb::GRID_LEVEL_SET ? in->background() / vs0 : 0.0;
    double vs = vs0;
    if (opt.voxelSize) vs = *opt.voxelSize;
    else if (opt.resolution) {
        const auto box = in->evalActiveVoxelBoundingBox();
        const openvdb::Vec3d ext = in->indexToWorld(box.max()) - in->indexToWorld(box.min());
        vs = std::max(ext[0], std::max(ext[1], ext[2])) / double(*opt.resolution);
    }
    const double hw = opt.halfWidth ? *opt.halfWidth : (hw0 > 0 ? hw0 : 3.0);
    const bool fog = in->getGridClass() != openvdb::GRID_LEVEL_SET;
    if (!fog && std::abs(vs - vs0) <= 1e-9 * vs0 && std::abs(hw - hw0) <= 1e-9 * hw0) {
        b.grid = in;
        return;
    }
    if (!(vs > 0) || !std::isfinite(vs)) throw UserError(src.path.string() + ": the voxel size must be > 0");
    // The surface's area from the input band (active voxels over its thickness), then
    // the new band's bytes, twice for the mesh levelSetRebuild extracts on the way.
    const double area = double(in->activeVoxelCount()) * vs0 * vs0 / std::max(1.0, fog ? 2.0 : 2.0 * hw0);
    checkMemoryBudget(2.0 * estimateBandBytes(area, vs, hw),
                      src.path.string() + ": grid \"" + in->getName() + "\" rebuilt at voxel size " + std::to_string(vs),
                      "use a larger --voxel-size or a smaller --half-width");
    double maxErr = -1, meanErr = -1;
    if (!fog && std::abs(vs - vs0) <= 1e-9 * vs0 && hw < hw0) {
        // Narrower at the same voxels: exact, the values beyond the new width leave the band.
        b.grid = in->deepCopy();
        const float bg = float(hw * vs);
        for (auto it = b.grid->tree().beginValueOn(); it; ++it)
            if (!(std::abs(*it) < bg)) {
                it.setValue(*it < 0 ? -bg : bg);
                it.setValueOff();
            }
        openvdb::tools::changeLevelSetBackground(b.grid->tree(), bg);
        openvdb::tools::pruneLevelSet(b.grid->tree());
        maxErr = meanErr = 0.0;
    } else {
        b.grid = rebuildLevelSet(*in, fog ? *src.iso : 0.0, vs, hw, &maxErr, &meanErr);
    }
    for (auto it = in->beginMeta(); it != in->endMeta(); ++it) // the input's metadata goes along
        if (!(*b.grid)[it->first]) b.grid->insertMeta(it->first, *it->second);
    b.grid->setGridClass(openvdb::GRID_LEVEL_SET);
    nlohmann::json r{{"from_voxel_size", vs0}, {"to_voxel_size", vs}, {"from_half_width", hw0}, {"to_half_width", hw}};
    if (fog) r["iso"] = *src.iso;
    if (maxErr >= 0) r["error_against_input"] = {{"max_abs_voxels", maxErr}, {"mean_abs_voxels", meanErr}};
    b.extra["resample"] = r;
    std::ostringstream w;
    w << src.path.string() << ": grid \"" << in->getName() << "\" "
      << (fog ? "rebuilt as the level set of its " + std::to_string(*src.iso) + " iso surface" : std::string("rebuilt"))
      << " at voxel size " << vs << " and half-width " << hw << " (was " << vs0 << (fog ? ", a fog volume)" : ", " + std::to_string(hw0) + ")");
    if (maxErr >= 0) w << "; against the input: max " << maxErr << ", mean " << meanErr << " voxels";
    b.warnings.push_back(w.str());
}

std::vector<BuiltObject> buildFromVdb(const SceneObject& o, const VdbSource& src, const BuildOptions& opt) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::string> notes;
    const auto grids = selectGrids(src, readGridFile(src.path), notes);
    std::vector<BuiltObject> out;
    for (const auto& found : grids) {
        // (readNvdb has refused NaN and Inf already; OpenVDB's reader does not look)
        if (gridFileKind(src.path) == GridFileKind::Vdb)
            if (const std::string bad = describeNonFinite(*found); !bad.empty())
                throw UserError(nonFiniteMessage(src.path.string(), found->getName(), bad));
        if (!found->hasUniformVoxels())
            throw UserError(src.path.string() + ": grid \"" + found->getName() + "\" has non-uniform voxels; dmap needs uniform voxels");
        BuiltObject b = baseObject(o, opt);
        if (src.everyGrid) b.name = found->getName().empty() ? o.name : found->getName();
        resample(src, found, opt, b);
        b.grid->setName(b.name);
        b.voxelSize = b.grid->voxelSize()[0];
        b.halfWidth = b.grid->background() / b.voxelSize;
        b.sourceDescription = "vdb " + src.path.filename().string() + " grid " + found->getName();
        referenceError(src, *b.grid, b);
        addStage(b, "load", secondsSince(t0));
        b.seconds = secondsSince(t0);
        out.push_back(std::move(b));
    }
    for (auto& n : notes) out.front().warnings.push_back(n);
    return out;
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
        if (auto shape = analyticShape(o.source)) {
            std::vector<BuiltObject> one; // BuiltObject moves only (its NanoVDB handle)
            one.push_back(buildAnalytic(o, *shape, opt));
            return one;
        }
        if (auto* m = std::get_if<MeshSource>(&o.source)) return buildMeshObject(o, *m, opt);
        if (auto* m = std::get_if<MaskSource>(&o.source)) return buildMaskObject(o, *m, opt);
        return buildFromVdb(o, std::get<VdbSource>(o.source), opt);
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
