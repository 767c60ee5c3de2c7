// The inputs of dmap render that are built or read with OpenVDB: scene, mesh and
// mask inputs built as OpenVDB grids, and .vdb files through OpenVDB's reader.
#include "cli/commands.h"

#include "core/base/errors.h"
#include "core/levelset/nano.h"
#include "cli/build.h"
#include "vdbio/vdb_file.h"

#include <chrono>

namespace dmap::cli {

std::vector<RenderObject> buildRenderObjects(const RenderArgs& a, const Scene& scene, nlohmann::json& warnings,
                                             Stages& stages, std::vector<size_t>& source) {
    if (!a.grid.empty()) throw UserError("--grid selects a grid of a .vdb/.nvdb input; " + a.input.string() + " is not one");
    const auto tb = std::chrono::steady_clock::now();
    std::vector<RenderObject> objects;
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        const SceneObject& so = scene.objects[i];
        for (auto& b : buildObject(so, a.build)) {
            for (const auto& w : b.warnings) {
                warnings.push_back(w);
                if (!a.quiet) warn(w);
            }
            objects.push_back(prepareObject(b, so));
            source.push_back(i);
        }
    }
    stages.emplace_back("build", std::chrono::duration<double>(std::chrono::steady_clock::now() - tb).count());
    return objects;
}

std::vector<DirectGrid> readVdbWithOpenVdb(const std::filesystem::path& path, Encoding encoding,
                                           const std::function<bool(const DirectGrid&)>& take, double& convertSeconds) {
    std::vector<DirectGrid> out;
    for (const auto& g : readVdb(path)) {
        DirectGrid d;
        d.name = g->getName();
        d.valueType = g->valueType();
        d.gridClass = openvdb::GridBase::gridClassToString(g->getGridClass());
        d.uniformVoxels = g->hasUniformVoxels();
        d.reference = referenceMetadata(*g);
        if (auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g); fg && take(d)) {
            if (const std::string bad = describeNonFinite(*fg); !bad.empty())
                throw UserError(nonFiniteMessage(path.string(), d.name, bad));
            const auto tc = std::chrono::steady_clock::now();
            d.nano = toNano(*fg, encoding, NanoUse::Render);
            convertSeconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - tc).count();
        }
        out.push_back(std::move(d));
    }
    return out;
}

} // namespace dmap::cli
