// prepareObject for built objects: the OpenVDB grid to NanoVDB (toNano), then
// the renderer's own preparation; render/ itself never sees OpenVDB.
#include "cli/build.h"

#include "core/levelset/nano.h"

#include <stdexcept>

namespace dmap {

RenderObject prepareObject(const BuiltObject& built, const SceneObject& spec) {
    // Objects built straight into NanoVDB (BuildOptions::nanoOutput) are for files.
    if (!built.grid) throw std::logic_error("prepareObject: \"" + built.name + "\" was built for a .nvdb file, not for rendering");
    const Encoding e = built.encoding == Encoding::Half ? Encoding::Float : built.encoding;
    RenderObject r = prepareObject(toNano(*built.grid, e, NanoUse::Render), spec);
    r.name = built.name;
    r.exact = built.exact ? built.exact : built.reference;
    return r;
}

} // namespace dmap
