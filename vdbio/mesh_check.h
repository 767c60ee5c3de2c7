// mesh_check.h: a mesh file's grammar, counts and numbers checked before
// OpenMesh reads it.
//
// OpenMesh's readers trust what a file declares: a PLY or OFF element count is
// reserved as it stands, a malformed OBJ face trips an assertion (abort), a PLY
// header of unknown lines keeps its reader busy, an unparsable coordinate drops
// its vertex (every later index then names another vertex), a non-finite binary
// STL triangle is dropped without a word. This pass reads the whole file with
// every count bounded by the file's size and refuses, naming the file, the line
// or element and what is valid, anything OpenMesh would not read as written.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

namespace dmap {

/// Coordinates a mesh may hold: finite, and at most this in magnitude.
constexpr double kMaxMeshCoordinate = 1e12;

/// What a checked file declares.
struct MeshDeclared {
    int64_t faces = -1; ///< polygons the file holds (-1: unknown, OM)
};

/// Checks `file` (the bytes OpenMesh will read: a decompressed copy for .gz) of
/// `format` ("obj", "ply", "stl", "off", "om"); `name` is the path for messages.
/// Throws UserError.
MeshDeclared checkMeshFile(const std::filesystem::path& name, const std::filesystem::path& file, const std::string& format);

} // namespace dmap
