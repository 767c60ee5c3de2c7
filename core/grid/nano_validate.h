// nano_validate.h: a NanoVDB grid buffer checked before anything trusts it.
//
// A .nvdb file is a memory image: its node offsets, counts and child offsets are
// followed as they are by every NanoVDB accessor, by dmap's renderer and by
// NanoVDB's own GridValidator (which walks the tree to check it). This walk
// follows nothing it has not checked first: every offset is bounded by the
// buffer, 32-byte aligned and lands on a node of the expected level, each node is
// reached exactly once, every node's origin is the one its parent's slot implies,
// and the map is finite and invertible. Then NanoVDB's checksum is compared where
// the grid carries one. NaN and infinite values are describeNonFinite's
// (nano_handle.h), which needs a sound tree. NanoVDB only, no libopenvdb.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace dmap {

/// The voxel indices a grid read from a file may hold: [-kIndexLimit, kIndexLimit).
/// Node bounds (origin + extent) then never overflow int32 in any reader or in
/// NanoVDB's statistics, and world positions stay exact in double.
constexpr int32_t kIndexLimit = int32_t(1) << 30;

/// Where a grid buffer came from, for messages: "<source>: grid <index> ..., at
/// byte <fileOffset + offset>".
struct NanoSource {
    std::string source;      ///< the file
    size_t gridIndex = 0;    ///< the grid's position in the file
    uint64_t fileOffset = 0; ///< the file byte where the grid buffer starts
};

/// Checks `bytes` bytes at `data` (32-byte aligned) hold one NanoVDB 32.x float,
/// Fp16 or Fp8 grid of gridSize `bytes` that NanoVDB's accessors and dmap's
/// renderer can use safely. Throws UserError naming the source, the grid, what is
/// wrong and the file byte where it is.
void validateNanoGrid(const void* data, uint64_t bytes, const NanoSource& where);

} // namespace dmap
