// Meshes (vdbio/mesh_io.h): the file as `dmap convert x.EXT` reads it; EXT is
// DMAP_FUZZ_MESH_EXT (ply, obj, stl, off, om), one target each.
#include "fuzz_util.h"
#include "vdbio/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const auto p = dmap::fuzz::writeInput(std::string("in.") + DMAP_FUZZ_MESH_EXT, data, size);
    return dmap::fuzz::run([&] {
        dmap::MeshFileInfo info;
        const dmap::TriangleMesh m = dmap::readMeshFile(p, &info);
        // What the callers rely on: every triangle's indices name a point.
        for (const auto& t : m.triangles)
            for (int k = 0; k < 3; ++k)
                if (t[k] >= m.points.size()) std::abort();
    });
}
