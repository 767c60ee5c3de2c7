// vdb_file.h: .vdb (OpenVDB) files, written atomically, with OpenVDB's library;
// .nvdb files and gridFileKind are nvdb_file.h (included).
//
// .vdb: float grids, optionally half-float storage; active-mask compression
// (inactive values dropped; Blender, Houdini and vdb_tool read it). Metadata on
// written grids follows docs/conventions.md (dmap:version, dmap:source,
// dmap:half_width, dmap:max_error).
#pragma once

#include "vdbio/nvdb_file.h"

#include "core/levelset/nano.h"

#include <openvdb/openvdb.h>

#include <filesystem>
#include <vector>

namespace dmap {

/// Idempotent openvdb::initialize().
void initVdb();

/// Writes the grids atomically; each grid's setSaveFloatAsHalf() chooses its storage.
void writeVdb(const std::filesystem::path& path, const openvdb::GridPtrVec& grids);

/// Reads every grid (UserError if the file is missing, truncated or not a VDB file).
openvdb::GridPtrVec readVdb(const std::filesystem::path& path);

/// Metadata key of the analytic shape a grid approximates (scene-source JSON).
constexpr const char* kReferenceMeta = "dmap:reference";

/// Adds dmap's metadata to a grid about to be written; `referenceJson` (if not
/// empty) is the analytic shape the grid approximates, as shapeJson() prints it.
void stampMetadata(openvdb::GridBase& grid, const std::string& source, double halfWidthVoxels,
                   double maxErrorVoxels /* < 0: unknown */, const std::string& referenceJson = {});

/// The grid's dmap:reference metadata, or "" if it has none.
std::string referenceMetadata(const openvdb::GridBase& grid);

} // namespace dmap
