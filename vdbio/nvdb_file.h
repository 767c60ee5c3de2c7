// nvdb_file.h: .nvdb (NanoVDB) files, written atomically, and which of the two
// grid formats a path names.
//
// .nvdb: NanoVDB float, Fp16 or Fp8 grids, uncompressed; they keep name, class and
// transform only (NanoVDB 10 has no free-form metadata). NanoVDB only, no
// libopenvdb. .vdb files: vdb_file.h.
#pragma once

#include "core/grid/nano_handle.h"

#include <filesystem>
#include <vector>

namespace dmap {

enum class GridFileKind { Vdb, Nvdb };
/// By extension; throws UserError naming the path and the valid extensions.
GridFileKind gridFileKind(const std::filesystem::path& path);

/// Writes the grids atomically.
void writeNvdb(const std::filesystem::path& path, const std::vector<NanoHandle>& handles);

/// Reads every grid (UserError if the file is missing or not a NanoVDB file).
std::vector<NanoHandle> readNvdb(const std::filesystem::path& path);

} // namespace dmap
