// vdb_file.h: .vdb (OpenVDB) and .nvdb (NanoVDB) files, written atomically.
//
// .vdb: float grids, optionally half-float storage; active-mask compression
// (inactive values dropped; Blender, Houdini and vdb_tool read it). .nvdb: NanoVDB float,
// Fp16 or Fp8 grids, uncompressed. Metadata on written grids follows DESIGN.md
// (dmap:version, dmap:source, dmap:half_width, dmap:max_error); .nvdb files keep
// name, class and transform only (NanoVDB 10 has no free-form metadata).
#pragma once

#include "core/nano.h"

#include <openvdb/openvdb.h>

#include <filesystem>
#include <vector>

namespace dmap {

/// Idempotent openvdb::initialize().
void initVdb();

enum class GridFileKind { Vdb, Nvdb };
/// By extension; throws UserError naming the path and the valid extensions.
GridFileKind gridFileKind(const std::filesystem::path& path);

/// Writes the grids atomically; each grid's setSaveFloatAsHalf() chooses its storage.
void writeVdb(const std::filesystem::path& path, const openvdb::GridPtrVec& grids);
void writeNvdb(const std::filesystem::path& path, const std::vector<NanoHandle>& handles);

/// Reads every grid (UserError if the file is missing, truncated or not a VDB file).
openvdb::GridPtrVec readVdb(const std::filesystem::path& path);
std::vector<NanoHandle> readNvdb(const std::filesystem::path& path);

/// Adds dmap's metadata to a grid about to be written.
void stampMetadata(openvdb::GridBase& grid, const std::string& source, double halfWidthVoxels,
                   double maxErrorVoxels /* < 0: unknown */);

} // namespace dmap
