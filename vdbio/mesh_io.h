// mesh_io.h: polygon meshes from files into core's plain TriangleMesh.
//
// Formats through OpenMesh: OBJ, PLY (ASCII and binary), STL (ASCII and binary),
// OFF, OM, and each of them gzip-compressed (".ply.gz", ...; decompressed with zlib
// into a temporary file beside the system temp folder, removed afterwards).
// Polygons are fan-triangulated. Points are read into double precision where the
// reader provides it. Only this file pair sees OpenMesh types.
//
// Every failure throws UserError naming the file and the problem: missing or empty
// file, unknown extension, unreadable content, a face index out of range, a binary
// STL whose triangle count disagrees with its size, no faces, non-finite coordinates.
#pragma once

#include "core/mesh/mesh_sdf.h"

#include <cstdint>
#include <filesystem>
#include <string>

namespace dmap {

struct MeshFileInfo {
    std::string format;        ///< "obj", "ply", "stl", "off", "om"
    bool compressed = false;   ///< read through gzip
    uint64_t polygons = 0;     ///< faces in the file
    uint64_t droppedFaces = 0; ///< faces the reader dropped (repeated vertex in one face)
};

/// Reads a mesh file (see the file comment); throws UserError naming `path`.
TriangleMesh readMeshFile(const std::filesystem::path& path, MeshFileInfo* info = nullptr);

/// Writes a triangle mesh with OpenMesh (format from the extension, no .gz; binary
/// where the format has a binary form and `binary` is set). For tests and tools.
void writeMeshFile(const std::filesystem::path& path, const TriangleMesh& mesh, bool binary = false);

/// True if `path` has a mesh extension this reader accepts (optionally + ".gz").
bool isMeshPath(const std::filesystem::path& path);

} // namespace dmap
