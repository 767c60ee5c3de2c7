// lazy_leaves.h: the leaves of a NanoVDB float grid decoded on first use.
//
// Why: a render of a closed surface reaches only part of its leaves (the side
// facing the camera, the outer half of the band), and fresh memory is costly on
// first touch.
// dmap's direct .vdb reader (vdbio/vdb_direct.h) can leave the NanoVDB buffer's
// leaves unwritten and hand the renderer this object instead: the sign of every
// value (all the ray marcher's acceleration masks need, render/march.h) is known
// up front, and a leaf's node (header, mask, 512 values: the eager reader's
// bytes) is decoded from the mapped file when a ray first reaches it.
//
// Where a leaf is decoded: into the next free slot of an arena, in the order
// rays reach them, so the memory touched is that of the decoded leaves (their
// slots in the grid's own leaf array would be spread over most of its pages).
// The grid's leaf array keeps its addresses (tree lookups, leaf indices), but the
// marcher reads values through node(i). completeGrid() writes every leaf into
// the grid's own array (for code that reads the grid directly).
//
// Readiness, the flag the hot loop tests: a leaf is ready when it and its 7
// neighbours on the + sides (the leaves a cell or stencil with a corner in it
// reads) are decoded. The renderer marks it (Marcher::ready()); decode() itself
// is thread-safe and idempotent, and gives the same bytes whichever thread runs it.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace dmap {

/// Bit z set where q[z] < 0 for the 8 values q[0..7] (a leaf row along z): the
/// rows LazyLeaves::signs packs and MarchAccel's masks are built from.
inline uint32_t negativeBits8(const float* q) {
#if defined(__SSE2__)
    const __m128 zero = _mm_setzero_ps();
    return uint32_t(_mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(q), zero)) |
                    (_mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(q + 4), zero)) << 4));
#else
    uint32_t r = 0;
    for (int z = 0; z < 8; ++z) r |= uint32_t(q[z] < 0.0f) << z;
    return r;
#endif
}

class LazyLeaves {
public:
    /// signs: leafCount * 8 words (see signs()); nodeBytes: one leaf node;
    /// gridLeaves: the grid's own (unwritten) leaf array.
    LazyLeaves(size_t leafCount, std::vector<uint64_t> signs, size_t nodeBytes, void* gridLeaves);
    virtual ~LazyLeaves();
    LazyLeaves(const LazyLeaves&) = delete;
    LazyLeaves& operator=(const LazyLeaves&) = delete;

    size_t count() const { return mCount; }
    /// Signs of leaf i's 512 values: word x, bit y * 8 + z set where the value is
    /// below zero (so -0 and NaN count as >= 0, as `v < 0` in the marcher).
    const uint64_t* signs(size_t i) const { return &mSigns[i * 8]; }
    /// Leaf i's origin (index space), known before it is written.
    virtual std::array<int32_t, 3> origin(size_t i) const = 0;

    /// Leaf i decoded (into the arena, unless the grid is complete). Safe from any thread.
    void decode(size_t i) {
        if (mState[i].load(std::memory_order_acquire) != kDone) decodeSlow(i);
    }
    /// Where leaf i's node is: valid once decode(i) has returned (in this thread,
    /// or in one this thread synchronised with through ready()).
    const void* node(size_t i) const { return mNode[i]; }
    /// Writes every leaf into the grid's own array (copying those in the arena) and
    /// frees the arena: the grid is then complete, byte for byte the eager reader's.
    /// Not while another thread decodes.
    void completeGrid(bool threaded = true);
    /// Leaves decoded so far (for tests and the report).
    size_t decodedCount() const;
    /// Bytes of the arena in use (decoded leaves' nodes).
    size_t arenaBytes() const { return mNext.load() * mNodeBytes; }

    bool ready(size_t i) const { return mReady[i].load(std::memory_order_acquire) != 0; }
    void setReady(size_t i) { mReady[i].store(1, std::memory_order_release); }

protected:
    /// Writes leaf i's whole node at dst (nodeBytes); called once per leaf and place.
    virtual void fill(size_t i, void* dst) const = 0;

private:
    static constexpr uint8_t kTodo = 0, kBusy = 1, kDone = 2;
    void decodeSlow(size_t i);
    std::vector<uint64_t> mSigns; ///< [leaf][8]
    size_t mCount, mNodeBytes;
    uint8_t* mGridLeaves;
    uint8_t* mArena = nullptr; ///< mCount nodes of address space; touched as slots are taken
    size_t mArenaBytes = 0;
    void* mMap = nullptr; ///< the arena's mapping: the arena from its first huge page boundary
    size_t mMapBytes = 0;
    std::atomic<size_t> mNext{0}; ///< next free arena slot
    std::unique_ptr<const void*[]> mNode;
    std::unique_ptr<std::atomic<uint8_t>[]> mState, mReady;
};

} // namespace dmap
