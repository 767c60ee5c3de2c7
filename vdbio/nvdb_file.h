// nvdb_file.h: .nvdb (NanoVDB) files, written atomically, and which of the two
// grid formats a path names.
//
// .nvdb: NanoVDB float, Fp16 or Fp8 grids, uncompressed or with NanoVDB's ZIP or
// BLOSC file codec; they keep name, class and transform only (NanoVDB 10 has no
// free-form metadata). NanoVDB only, no libopenvdb. .vdb files: vdb_file.h.
#pragma once

#include "core/grid/nano_handle.h"

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace dmap {

enum class GridFileKind { Vdb, Nvdb };
/// By extension; throws UserError naming the path and the valid extensions.
GridFileKind gridFileKind(const std::filesystem::path& path);

/// NanoVDB's file codecs (nanovdb::io::Codec): what nanovdb_print, nanovdb_validate
/// and NanoVDB's readGrids read back.
enum class NvdbCodec { None, Zip, Blosc };
/// "none", "zip", "blosc"; parseNvdbCodec throws UserError naming the valid ones.
const char* toString(NvdbCodec c);
NvdbCodec parseNvdbCodec(const std::string& s);

/// Writes the grids atomically. Zip: one zlib stream per grid, its deflate blocks
/// compressed in parallel (level 6); Blosc: NanoVDB's 1 GB chunks, zstd (level 3)
/// inside Blosc (shuffled by 2 bytes for fp16), on the threads TBB may use. Returns the file's size in bytes.
uint64_t writeNvdb(const std::filesystem::path& path, const std::vector<NanoHandle>& handles,
                   NvdbCodec codec = NvdbCodec::None);

/// Reads every grid (UserError if the file is missing or not a NanoVDB file).
std::vector<NanoHandle> readNvdb(const std::filesystem::path& path);

} // namespace dmap
