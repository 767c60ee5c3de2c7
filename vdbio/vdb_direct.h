// vdb_direct.h: a direct, parallel .vdb -> NanoVDB reader for the renderer.
//
// Why hand-written: OpenVDB's reader (io::Stream / io::File) is serial and builds a
// full OpenVDB tree that the renderer would only copy into a NanoVDB buffer
// (openToNanoVDB); fresh memory is costly on first touch, so two full copies of
// the grid dominate `dmap render s.vdb`. This reader maps the
// file (its pages are in the page cache: no zeroing), parses the small serial parts
// (header, metadata, transform, root/internal topology) with a bounded cursor and
// decodes every leaf in parallel straight into one NanoVDB buffer. No library does
// this: OpenVDB 10 and NanoVDB 10 offer only the two-copy path.
//
// The result equals toNano(grid, Encoding::Float, NanoUse::Render) of the grid
// OpenVDB reads: same topology, all 512 values of every leaf (inactive ones too),
// masks, tile values, index/world/node bounding boxes, active voxel count, name,
// class, map and voxel size; no checksum (as NanoUse::Render). The byte layout
// follows nanovdb/util/OpenToNanoVDB.h; the bounding boxes and node flags are
// what nanovdb::gridStats(StatsMode::BBox) writes, computed from the file's
// masks (bboxStats) so that they need no written leaf.
//
// For the renderer the leaves can stay unwritten (lazyLeaves): each leaf's values
// are decoded once into a scratch for their signs, and a leaf's node is decoded
// again (a zip or blosc leaf decompressed again), into an arena, when a ray first
// reaches it (core/grid/lazy_leaves.h).
//
// Handled: file format version 224 (what OpenVDB 6-10's io::File/io::Stream,
// vdb_tool and dmap's writeVdb write), grid compression none / zip / active mask /
// blosc and their combinations, half-float storage, file and grid metadata (skipped
// by their size prefix; "name" and "class" are read), the linear maps AffineMap,
// UnitaryMap, ScaleMap, UniformScaleMap, ScaleTranslateMap, UniformScaleTranslateMap
// and TranslationMap. Anything else (older versions, instanced grids, other maps,
// singular matrices, unknown compression bits, grid types OpenVDB 10 does not
// register, grid names of 256 characters or more) returns std::nullopt so the
// caller can use readVdb().
//
// It needs no OpenVDB library code (only its header-only math: Coord, Vec3, Mat4):
// the map, grid-type and grid-class parsing and the half-float conversion OpenVDB
// would do are dmap's own (vdbformat below, tested against OpenVDB).
#pragma once

#include "core/grid/lazy_leaves.h"
#include "core/grid/nano_handle.h"

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace dmap {

/// GridBase::gridClassToString(GRID_LEVEL_SET).
constexpr const char* kLevelSetClass = "level set";

/// One grid of a .vdb file as the direct reader sees it.
struct DirectGrid {
    std::string name;      ///< grid name (the "name" metadata, as GridBase::getName())
    std::string valueType; ///< as GridBase::valueType(), e.g. "float", "vec3s"
    std::string gridClass; ///< as GridBase::gridClassToString(), e.g. "level set"
    std::string reference; ///< the "dmap:reference" metadata (an analytic shape's JSON), or ""
    bool uniformVoxels = true;       ///< the map has a uniform scale (float grids)
    std::optional<NanoHandle> nano;  ///< NanoVDB float grid; only for FloatGrids
    /// With lazyLeaves: nano's leaves, unwritten until decoded (keeps the file
    /// mapped). The grid is complete once lazy->completeGrid() has run.
    std::shared_ptr<LazyLeaves> lazy;
};

/// Reads every grid of a .vdb file; FloatGrids (Tree_float_5_4_3, also with
/// half-float storage) are decoded into NanoVDB float grids, leaves in parallel
/// when `threaded` (1 and N threads give identical buffers). Returns std::nullopt
/// for files it does not handle (see the header comment). Throws UserError naming
/// the path for missing, truncated or damaged files; never reads past the end of
/// the file. Refuses (ResourceError) grids whose buffer would exceed the memory
/// budget, before allocating.
/// lazyLeaves: every float grid's leaves are left unwritten, their signs known
/// (core/grid/lazy_leaves.h): the renderer decodes the leaves its rays reach. The
/// file is still read whole (each leaf's values are decoded once for its signs),
/// so damaged files are refused here all the same.
std::optional<std::vector<DirectGrid>> readVdbDirect(const std::filesystem::path& path, bool threaded = true,
                                                     bool lazyLeaves = false);

/// Walks every part of a .vdb file that OpenVDB's io::Stream reads (header,
/// descriptors, metadata, transforms, root tables, node masks, every value
/// array's metadata, sizes and chunks, leaf origins), as it would read them,
/// without building a tree: OpenVDB trusts the file's counts and chunk sizes
/// (a negative Blosc chunk size overflows its buffer, a count of 2^32 loops that
/// often). Throws UserError naming the path, the problem and the byte for a file
/// OpenVDB must not be given; version 224 files of registered value grids pass.
void checkVdbStructure(const std::filesystem::path& path);

/// What OpenVDB's library would compute while reading, done without it.
namespace vdbformat {
/// GridBase::createGrid(treeType)->valueType() for the grid types OpenVDB 10
/// registers ("Tree_float_5_4_3" -> "float"); nullptr for any other type.
const char* registeredValueType(const std::string& treeType);
/// GridBase::gridClassToString(GridBase::stringToGridClass(stored)): "level set",
/// "fog volume", "staggered" (trimmed, any case), else "unknown".
std::string gridClassName(const std::string& stored);
/// math::half(bits) as float, exactly (every half is a float).
float halfToFloat(uint16_t bits);
} // namespace vdbformat

/// Whether a .vdb file written by OpenVDB's io::File is whole: every grid's end
/// offset inside the file and the last one at its end. A write cut short by a full
/// disk or a file-size limit fails this (io::File does not check its stream).
bool vdbFileComplete(const std::filesystem::path& path);

} // namespace dmap
