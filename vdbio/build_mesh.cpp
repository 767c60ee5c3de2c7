// Mesh sources: not built yet (issue 4 adds OpenMesh input and mesh-to-volume).
#include "build.h"

#include "core/errors.h"

namespace dmap {

std::vector<BuiltObject> buildMeshObject(const SceneObject&, const MeshSource& src, const BuildOptions&) {
    throw UserError(src.path.string() + ": mesh input is not available in this build yet");
}

} // namespace dmap
