// Mask sources: not built yet (issue 5 adds NIfTI/NRRD/raw input and surface nets).
#include "build.h"

#include "core/errors.h"

namespace dmap {

std::vector<BuiltObject> buildMaskObject(const SceneObject&, const MaskSource& src, const BuildOptions&) {
    throw UserError(src.path.string() + ": mask input is not available in this build yet");
}

} // namespace dmap
