// prepareObject for built objects: the OpenVDB grid to NanoVDB (toNano), then
// the renderer's own preparation; render/ itself never sees OpenVDB.
#include "cli/build.h"

#include "core/levelset/nano.h"

namespace dmap {

RenderObject prepareObject(const BuiltObject& built, const SceneObject& spec) {
    const Encoding e = built.encoding == Encoding::Half ? Encoding::Float : built.encoding;
    RenderObject r = prepareObject(toNano(*built.grid, e, NanoUse::Render), spec);
    r.name = built.name;
    r.exact = built.exact ? built.exact : built.reference;
    return r;
}

} // namespace dmap
