// prepareObject for built objects: the renderer's one use of OpenVDB (toNano),
// in a translation unit of its own so programs that render only NanoVDB grids
// (the front end, cli/) link renderer.cpp without libopenvdb.
#include "renderer.h"

#include "core/nano.h"
#include "vdbio/build.h"

namespace dmap {

RenderObject prepareObject(const BuiltObject& built, const SceneObject& spec) {
    const Encoding e = built.encoding == Encoding::Half ? Encoding::Float : built.encoding;
    RenderObject r = prepareObject(toNano(*built.grid, e, NanoUse::Render), spec);
    r.name = built.name;
    r.exact = built.exact;
    return r;
}

} // namespace dmap
