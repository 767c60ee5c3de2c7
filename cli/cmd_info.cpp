// dmap info: what a .vdb / .nvdb file holds, as text or JSON.
#include "cli/commands.h"

#include "core/base/errors.h"
#include "vdbio/vdb_file.h"

#include <nanovdb/NanoVDB.h>

#include <iomanip>
#include <algorithm>
#include <iostream>

namespace dmap::cli {
namespace {

using json = nlohmann::json;

json vec(double x, double y, double z) { return json::array({x, y, z}); }

json metaValue(const openvdb::Metadata& m) {
    const std::string t = m.typeName();
    if (t == "string") return static_cast<const openvdb::StringMetadata&>(m).value();
    if (t == "double") return static_cast<const openvdb::DoubleMetadata&>(m).value();
    if (t == "float") return static_cast<const openvdb::FloatMetadata&>(m).value();
    if (t == "int32") return static_cast<const openvdb::Int32Metadata&>(m).value();
    if (t == "int64") return static_cast<const openvdb::Int64Metadata&>(m).value();
    if (t == "bool") return static_cast<const openvdb::BoolMetadata&>(m).value();
    return m.str();
}

json vdbGridInfo(const openvdb::GridBase& g) {
    json j;
    j["name"] = g.getName();
    j["class"] = openvdb::GridBase::gridClassToString(g.getGridClass());
    j["value_type"] = g.valueType();
    bool half = false;
    if (auto m = g.getMetadata<openvdb::BoolMetadata>("is_saved_as_half_float")) half = m->value();
    j["encoding"] = g.valueType() == "float" ? (half ? "half" : "float") : g.valueType();
    const openvdb::Vec3d vs = g.voxelSize();
    j["voxel_size"] = vec(vs[0], vs[1], vs[2]);
    j["uniform_voxels"] = g.hasUniformVoxels();
    j["linear_transform"] = g.transform().isLinear();
    if (auto f = dynamic_cast<const openvdb::FloatGrid*>(&g)) j["background"] = f->background();
    else if (auto d = dynamic_cast<const openvdb::DoubleGrid*>(&g)) j["background"] = d->background();
    else j["background"] = nullptr;
    j["active_voxels"] = g.activeVoxelCount();
    const openvdb::CoordBBox b = g.evalActiveVoxelBoundingBox();
    if (b.empty()) {
        j["index_bbox"] = nullptr;
        j["world_bbox"] = nullptr;
    } else {
        j["index_bbox"] = {vec(b.min().x(), b.min().y(), b.min().z()), vec(b.max().x(), b.max().y(), b.max().z())};
        const openvdb::BBoxd w = g.transform().indexToWorld(b);
        j["world_bbox"] = {vec(w.min()[0], w.min()[1], w.min()[2]), vec(w.max()[0], w.max()[1], w.max()[2])};
    }
    j["memory_bytes"] = g.memUsage();
    json meta = json::object();
    for (auto it = g.beginMeta(); it != g.endMeta(); ++it) {
        const std::string& k = it->first;
        if (k == "name" || k == "class" || k == "is_saved_as_half_float" || k == "file_bbox_min" ||
            k == "file_bbox_max" || k == "file_mem_bytes" || k == "file_voxel_count" ||
            k == "file_compression" || k == "value_type" || k == "vector_type")
            continue;
        meta[k] = metaValue(*it->second);
    }
    j["metadata"] = meta;
    return j;
}

template <typename BuildT>
json nanoBackground(const NanoHandle& h) {
    if (const auto* g = h.grid<BuildT>()) return g->tree().background();
    return nullptr;
}

json nanoGridInfo(const NanoHandle& h) {
    const nanovdb::GridMetaData* m = h.gridMetaData();
    json j;
    j["name"] = m->shortGridName();
    switch (m->gridClass()) { // the same names as OpenVDB's, so both formats read alike
    case nanovdb::GridClass::LevelSet: j["class"] = "level set"; break;
    case nanovdb::GridClass::FogVolume: j["class"] = "fog volume"; break;
    case nanovdb::GridClass::Staggered: j["class"] = "staggered"; break;
    default: j["class"] = nanovdb::toStr(m->gridClass()); break;
    }
    j["value_type"] = nanovdb::toStr(m->gridType());
    std::string enc = nanovdb::toStr(m->gridType());
    json bg = nullptr;
    switch (m->gridType()) {
    case nanovdb::GridType::Float: enc = "float"; bg = nanoBackground<float>(h); break;
    case nanovdb::GridType::Fp16: enc = "fp16"; bg = nanoBackground<nanovdb::Fp16>(h); break;
    case nanovdb::GridType::Fp8: enc = "fp8"; bg = nanoBackground<nanovdb::Fp8>(h); break;
    default: break;
    }
    j["encoding"] = enc;
    const nanovdb::Vec3R vs = m->voxelSize();
    j["voxel_size"] = vec(vs[0], vs[1], vs[2]);
    j["background"] = bg;
    j["active_voxels"] = m->activeVoxelCount();
    const auto ib = m->indexBBox();
    if (m->activeVoxelCount() == 0) {
        j["index_bbox"] = nullptr;
        j["world_bbox"] = nullptr;
    } else {
        j["index_bbox"] = {vec(ib.min()[0], ib.min()[1], ib.min()[2]), vec(ib.max()[0], ib.max()[1], ib.max()[2])};
        // One rule for .vdb and .nvdb: the world box of the active voxels' centres, as
        // OpenVDB's indexToWorld(evalActiveVoxelBoundingBox()) gives it (NanoVDB's own
        // worldBBox reaches the far faces of the last voxels instead).
        nanovdb::Vec3d lo(1e300), hi(-1e300);
        for (int c = 0; c < 8; ++c) {
            const nanovdb::Vec3d p((c & 1 ? ib.max() : ib.min())[0], (c & 2 ? ib.max() : ib.min())[1], (c & 4 ? ib.max() : ib.min())[2]);
            const nanovdb::Vec3d w = m->map().applyMap(p);
            for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], w[a]), hi[a] = std::max(hi[a], w[a]);
        }
        j["world_bbox"] = {vec(lo[0], lo[1], lo[2]), vec(hi[0], hi[1], hi[2])};
    }
    j["memory_bytes"] = m->gridSize();
    j["metadata"] = json::object();
    return j;
}

std::string fmtVec(const json& v) {
    if (v.is_null()) return "empty";
    std::ostringstream s;
    s << "(" << v[0].dump() << ", " << v[1].dump() << ", " << v[2].dump() << ")";
    return s.str();
}

void printText(const json& info) {
    std::cout << info["file"].get<std::string>() << ": " << info["format"].get<std::string>() << ", "
              << info["grids"].size() << " grid" << (info["grids"].size() == 1 ? "" : "s") << "\n";
    for (const json& g : info["grids"]) {
        std::cout << "grid \"" << g["name"].get<std::string>() << "\"\n";
        auto row = [](const char* k, const std::string& v) { std::cout << "  " << std::left << std::setw(16) << k << " " << v << "\n"; };
        row("class", g["class"].get<std::string>());
        row("value type", g["value_type"].get<std::string>() + " (" + g["encoding"].get<std::string>() + ")");
        row("voxel size", fmtVec(g["voxel_size"]));
        row("background", g["background"].dump());
        row("active voxels", g["active_voxels"].dump());
        row("index bbox", g["index_bbox"].is_null() ? "empty" : fmtVec(g["index_bbox"][0]) + " - " + fmtVec(g["index_bbox"][1]));
        row("world bbox", g["world_bbox"].is_null() ? "empty" : fmtVec(g["world_bbox"][0]) + " - " + fmtVec(g["world_bbox"][1]));
        row("memory", formatBytes(g["memory_bytes"].get<double>()));
        for (auto it = g["metadata"].begin(); it != g["metadata"].end(); ++it)
            row(("  " + it.key()).c_str(), it.value().is_string() ? it.value().get<std::string>() : it.value().dump());
    }
}

} // namespace

int runInfo(const InfoArgs& a) {
    json info;
    info["file"] = a.file.string();
    json grids = json::array();
    if (gridFileKind(a.file) == GridFileKind::Vdb) {
        info["format"] = "OpenVDB";
        for (const auto& g : readVdb(a.file)) grids.push_back(vdbGridInfo(*g));
    } else {
        info["format"] = "NanoVDB";
        for (const auto& h : readNvdb(a.file)) grids.push_back(nanoGridInfo(h));
    }
    info["grids"] = grids;
    if (a.json) std::cout << info.dump(2) << "\n";
    else printText(info);
    return 0;
}

} // namespace dmap::cli
