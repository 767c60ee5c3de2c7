// render/march/accel.h: MarchAccel, which cells and blocks of one grid a ray must
// examine, built once per grid in parallel. A crossing of the trilinear field can
// only lie in a cell whose 8 corners do not all share the ray's sign (inside a
// cell the field is a convex combination of its corners). Per ray sign it holds:
//   - per leaf, a 512-bit mask of the cells (lower corner in the leaf, upper
//     corners possibly in a neighbour) with a corner of the other sign: exact,
//     from the decoded values the marcher interpolates, so encodings need no margin;
//   - per lower node, per 8^3 child slot (leaf or tile), the Chebyshev distance in
//     slots to the nearest slot holding such a cell (0: this one does);
// and boxes holding every cell with corners of both signs (startBoxes), from which
// the renderer rasterises per pixel a start depth (render/start_depth.h).
#pragma once

#include "render/march/basics.h"

#include "core/base/errors.h"
#include "core/base/huge_pages.h"

#include "core/grid/lazy_leaves.h"
#include "core/grid/nanovdb_layout.h"

#include <nanovdb/NanoVDB.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace dmap::detail {

/// Which cells and blocks of one grid a ray of either sign must examine (see the
/// file comment). Built once per grid and shared read-only by every thread.
template <typename BuildT>
struct MarchAccel {
    using GridT = nanovdb::NanoGrid<BuildT>;
    using AccT = nanovdb::DefaultReadAccessor<BuildT>;
    using LeafT = typename GridT::TreeType::LeafNodeType;
    using LowerT = typename GridT::TreeType::Node1;

    const LeafT* firstLeaf = nullptr;
    const LowerT* firstLower = nullptr;
    size_t leafCount = 0, lowerCount = 0;
    /// [leaf][sign][8]: bit y * 8 + z of word x set = the cell with lower corner at
    /// (x, y, z) in the leaf has a corner of the other sign (sign 0: rays outside).
    HugeVector<uint64_t> leafCells;
    /// [lower node][sign][4096]: 0 if child slot n (leaf or tile) holds such a cell,
    /// else the Chebyshev distance (in slots, at most kMaxSlotDistance) from slot n
    /// to the nearest slot of the node that does: a ray in slot n with distance k
    /// can leap the box of slots within k - 1 of n (clamped to the node).
    HugeVector<uint8_t> lowerDist;
    static constexpr int kMaxSlotDistance = 16; // a node is 16 slots across

    /// Cells (by lower corner, inclusive) lo..hi: the region [lo, hi + 1] in index space.
    struct CellBox {
        nanovdb::Coord lo, hi;
    };
    /// For the start-depth prepass (render/start_depth.h): boxes that together hold
    /// every cell where the field can change sign: per leaf and per lower-node tile
    /// slot the bounding box of its mixed cells (corners of both signs), plus every
    /// upper-node or root tile the marcher would not leap (|value| below
    /// kMinLeapValueVoxels), grown by one voxel. Empty and startBoxesValid false if
    /// the background itself cannot be leapt.
    HugeVector<CellBox> startBoxes;
    bool startBoxesValid = false;

    /// Appends, per 4^3 quarter of a block with cell masks m (see cellMasks), the box
    /// of its mixed cells: a surface crossing the block at a slant has a deep box in
    /// the view direction; quarters keep the start depth within a few voxels of it.
    /// Each box from bit tests per quarter: which x words, y rows and z bits hold a
    /// mixed cell.
    static void mixedBoxes(const nanovdb::Coord& org, const uint64_t m[16], std::vector<CellBox>& out) {
        uint64_t mixed[8], any = 0;
        for (int w = 0; w < 8; ++w) any |= mixed[w] = m[w] & m[8 + w];
        if (!any) return;
        // Bits y * 8 + z of the quarter's y half qy and z half qz.
        constexpr uint64_t kRows[2] = {0x00000000FFFFFFFFull, 0xFFFFFFFF00000000ull};
        constexpr uint64_t kCols[2] = {0x0F0F0F0F0F0F0F0Full, 0xF0F0F0F0F0F0F0F0ull};
        for (int q = 0; q < 8; ++q) {
            const int qx = (q >> 2) & 1, qy = (q >> 1) & 1, qz = q & 1;
            const uint64_t sel = kRows[qy] & kCols[qz];
            uint64_t u = 0;
            uint32_t xs = 0; // bit x: word x has a mixed cell in the quarter
            for (int x = 4 * qx; x < 4 * qx + 4; ++x) {
                const uint64_t p = mixed[x] & sel;
                xs |= uint32_t(p != 0) << x;
                u |= p;
            }
            if (!u) continue;
            uint32_t ys = 0, zs = 0;
            for (int y = 4 * qy; y < 4 * qy + 4; ++y) {
                const uint32_t row = uint32_t((u >> (8 * y)) & 0xFFu);
                ys |= uint32_t(row != 0) << y;
                zs |= row;
            }
            out.push_back({org.offsetBy(__builtin_ctz(xs), __builtin_ctz(ys), __builtin_ctz(zs)),
                           org.offsetBy(31 - __builtin_clz(xs), 31 - __builtin_clz(ys), 31 - __builtin_clz(zs))});
        }
    }

    static size_t signIndex(int s0) { return s0 > 0 ? 0 : 1; }
    const uint64_t* cells(const LeafT* leaf, int s0) const {
        return &leafCells[(size_t(leaf - firstLeaf) * 2 + signIndex(s0)) * 8];
    }
    const uint8_t* dist(const LowerT* node, int s0) const {
        return &lowerDist[(size_t(node - firstLower) * 2 + signIndex(s0)) * LowerT::SIZE];
    }

    /// Slot distances of one node from its 4096 "holds a cell" bits (rows[x][y], bit z),
    /// by repeated 3x3x3 dilation of the bit set: distance k = first dilation reaching n.
    static void slotDistances(const uint16_t blocked[16][16], uint8_t out[4096]) {
        uint16_t cur[16][16], ty[16][16], tz[16][16];
        bool any = false;
        for (int x = 0; x < 16; ++x)
            for (int y = 0; y < 16; ++y) {
                cur[x][y] = blocked[x][y];
                any |= cur[x][y] != 0;
                for (int z = 0; z < 16; ++z) out[x * 256 + y * 16 + z] = (cur[x][y] >> z) & 1 ? 0 : uint8_t(kMaxSlotDistance);
            }
        if (!any) return;
        for (int k = 1; k < kMaxSlotDistance; ++k) {
            for (int x = 0; x < 16; ++x)
                for (int y = 0; y < 16; ++y) {
                    const uint32_t r = cur[x][y];
                    tz[x][y] = uint16_t((r | (r << 1) | (r >> 1)) & 0xFFFFu);
                }
            for (int x = 0; x < 16; ++x)
                for (int y = 0; y < 16; ++y)
                    ty[x][y] = tz[x][y] | (y > 0 ? tz[x][y - 1] : 0) | (y < 15 ? tz[x][y + 1] : 0);
            bool full = true;
            for (int x = 0; x < 16; ++x)
                for (int y = 0; y < 16; ++y) {
                    const uint16_t r = ty[x][y] | (x > 0 ? ty[x - 1][y] : 0) | (x < 15 ? ty[x + 1][y] : 0);
                    for (uint32_t fresh = uint32_t(r & ~cur[x][y]); fresh; fresh &= fresh - 1)
                        out[x * 256 + y * 16 + __builtin_ctz(fresh)] = uint8_t(k);
                    full &= r == 0xFFFFu;
                    tz[x][y] = r; // the next level, kept apart until every row is done
                }
            for (int x = 0; x < 16; ++x)
                for (int y = 0; y < 16; ++y) cur[x][y] = tz[x][y];
            if (full) break;
        }
    }

    /// A leaf's neighbour block on its + sides: a leaf (index) or a tile (value).
    struct Neighbour {
        int32_t leaf = -1; ///< index from firstLeaf, or -1 for a tile
        float tile = 0.0f; ///< the tile's value (stored units) when leaf < 0
    };
    /// [leaf][b], b = (dx << 2) | (dy << 1) | dz in {0,1}^3 (entry 0 unused): the 7
    /// neighbours whose values the leaf's + face cells read.
    HugeVector<Neighbour> leafNeighbours;
    const Neighbour* neighbours(const LeafT* leaf) const { return &leafNeighbours[size_t(leaf - firstLeaf) * 8]; }

    /// Signs (bit set = negative) of the 9^3 lattice values from org to org + 8:
    /// rows[x][y] bit z. The block is a leaf or, if leaf is null, a tile of value tile.
    /// first: the grid's first leaf; lazy: its leaves' signs, if they are decoded
    /// lazily (then no leaf value is read). nbOut: if not null, the 7 neighbours
    /// found (indices from first).
    static void blockSigns(const AccT& acc, const nanovdb::Coord& org, const LeafT* leaf, float tile, uint16_t rows[9][9],
                           const LeafT* first, const LazyLeaves* lazy, Neighbour* nbOut = nullptr) {
        const uint64_t* own = lazy && leaf ? lazy->signs(size_t(leaf - first)) : nullptr;
        for (int x = 0; x < 8; ++x) // every one of the 81 rows is assigned once below
            for (int y = 0; y < 8; ++y) {
                uint16_t r = 0;
                if (own) {
                    r = uint16_t((own[x] >> (8 * y)) & 0xFFu);
                } else if (leaf) {
                    if constexpr (std::is_same_v<BuildT, float>) { // 8 compares and two sign masks
                        r = uint16_t(negativeBits8(leaf->data()->mValues + (x * 64 + y * 8)));
                    } else {
                        for (int z = 0; z < 8; ++z) r |= uint16_t(leaf->getValue(uint32_t(x * 64 + y * 8 + z)) < 0.0f) << z;
                    }
                } else if (tile < 0.0f) {
                    r = 0xFF;
                }
                rows[x][y] = r;
            }
        // The 7 neighbour blocks on the + sides: faces, edges and the corner.
        const LeafT* nl[8];
        bool nneg[8]; // tile sign where the neighbour is not a leaf
        for (int b = 1; b < 8; ++b) {
            const nanovdb::Coord q = org.offsetBy(8 * ((b >> 2) & 1), 8 * ((b >> 1) & 1), 8 * (b & 1));
            nl[b] = acc.probeLeaf(q);
            const float tv = nl[b] ? 0.0f : float(acc.getValue(q));
            nneg[b] = !nl[b] && tv < 0.0f;
            if (nbOut) nbOut[b] = nl[b] ? Neighbour{int32_t(nl[b] - first), 0.0f} : Neighbour{-1, tv};
        }
        auto neg = [&](int b, uint32_t x, uint32_t y, uint32_t z) {
            if (!nl[b]) return nneg[b];
            if (lazy) return bool((lazy->signs(size_t(nl[b] - first))[x] >> ((y << 3) | z)) & 1u);
            return nl[b]->getValue((x << 6) | (y << 3) | z) < 0.0f;
        };
        for (uint32_t x = 0; x < 8; ++x)
            for (uint32_t y = 0; y < 8; ++y) rows[x][y] |= uint16_t(neg(1, x, y, 0)) << 8; // +z face
        for (uint32_t x = 0; x < 8; ++x) {
            uint16_t r = 0;
            for (uint32_t z = 0; z < 8; ++z) r |= uint16_t(neg(2, x, 0, z)) << z; // +y face
            rows[x][8] = uint16_t(r | (uint16_t(neg(3, x, 0, 0)) << 8));      // +y+z edge
        }
        for (uint32_t y = 0; y < 8; ++y) {
            uint16_t r = 0;
            for (uint32_t z = 0; z < 8; ++z) r |= uint16_t(neg(4, 0, y, z)) << z; // +x face
            rows[8][y] = uint16_t(r | (uint16_t(neg(5, 0, y, 0)) << 8));      // +x+z edge
        }
        uint16_t r = 0;
        for (uint32_t z = 0; z < 8; ++z) r |= uint16_t(neg(6, 0, 0, z)) << z; // +x+y edge
        rows[8][8] = uint16_t(r | (uint16_t(neg(7, 0, 0, 0)) << 8));      // corner
    }

    /// The two cell masks of a block from its 9^3 signs: out[0..7] cells with a
    /// negative corner (examined by rays outside), out[8..15] with a corner >= 0.
    static void cellMasks(const uint16_t rows[9][9], uint64_t out[16]) {
        for (int x = 0; x < 8; ++x) {
            uint64_t wn = 0, wp = 0;
            for (int y = 0; y < 8; ++y) {
                const uint32_t n = rows[x][y] | rows[x][y + 1] | rows[x + 1][y] | rows[x + 1][y + 1];
                const uint32_t p = (~rows[x][y] | ~rows[x][y + 1] | ~rows[x + 1][y] | ~rows[x + 1][y + 1]) & 0x1FFu;
                wn |= uint64_t((n | (n >> 1)) & 0xFFu) << (8 * y);
                wp |= uint64_t((p | (p >> 1)) & 0xFFu) << (8 * y);
            }
            out[x] = wn;
            out[8 + x] = wp;
        }
    }

    /// Per tile slot (x, y, z) of a lower node, bit z of same[x][y]: the slot and
    /// its 7 + neighbours (x, y, z + 0/1 each; past the node's + faces, the blocks
    /// of the next nodes or tiles, one accessor query each) are all tiles of one
    /// sign, so every cell with a corner in the slot has that sign. By rows of
    /// child and sign bits, not neighbour by neighbour per slot: the + layer's slots
    /// are one accessor query each instead of 7 per face slot.
    static void uniformSlots(const AccT& acc, const LowerT& node, uint16_t same[16][16]) {
        const auto* data = node.data();
        uint32_t C[17][17] = {}, N[17][17] = {}; // bit z: child, negative tile; index 16: the + layer
        for (uint32_t x = 0; x < 16; ++x)
            for (uint32_t y = 0; y < 16; ++y) {
                uint32_t c = 0, g = 0;
                for (uint32_t z = 0; z < 16; ++z) {
                    const uint32_t n = (x << 8) | (y << 4) | z;
                    const bool child = data->isChild(n);
                    c |= uint32_t(child) << z;
                    g |= uint32_t(!child && data->getValue(n) < 0.0f) << z;
                }
                C[x][y] = c;
                N[x][y] = g;
            }
        const nanovdb::Coord org = node.origin();
        auto outside = [&](uint32_t x, uint32_t y, uint32_t z) { // a slot of the + layer
            const nanovdb::Coord q = org.offsetBy(int(x) * 8, int(y) * 8, int(z) * 8);
            const bool child = acc.probeLeaf(q) != nullptr;
            C[x][y] |= uint32_t(child) << z;
            N[x][y] |= uint32_t(!child && acc.getValue(q) < 0.0f) << z;
        };
        for (uint32_t x = 0; x < 17; ++x)
            for (uint32_t y = 0; y < 17; ++y) {
                if (x == 16 || y == 16)
                    for (uint32_t z = 0; z < 17; ++z) outside(x, y, z);
                else
                    outside(x, y, 16);
            }
        for (uint32_t x = 0; x < 16; ++x)
            for (uint32_t y = 0; y < 16; ++y) {
                const uint32_t co = C[x][y] | C[x][y + 1] | C[x + 1][y] | C[x + 1][y + 1];
                const uint32_t no = N[x][y] | N[x][y + 1] | N[x + 1][y] | N[x + 1][y + 1];
                const uint32_t na = N[x][y] & N[x][y + 1] & N[x + 1][y] & N[x + 1][y + 1];
                const uint32_t anyChild = co | (co >> 1), anyNeg = no | (no >> 1), allNeg = na & (na >> 1);
                same[x][y] = uint16_t(~(anyChild | (anyNeg & ~allNeg)) & 0xFFFFu);
            }
    }

    /// The grid's lazily decoded leaves (core/lazy_leaves.h), or null.
    LazyLeaves* lazy = nullptr;

    /// threaded: TBB over leaves and lower nodes (the result does not depend on it).
    /// lazyLeaves: the grid's leaves are decoded on first use (float grids only);
    /// the masks then come from their signs.
    MarchAccel(const GridT& grid, bool threaded, LazyLeaves* lazyLeaves = nullptr) : lazy(lazyLeaves) {
        const auto& tree = grid.tree();
        leafCount = tree.nodeCount(0);
        lowerCount = tree.nodeCount(1);
        if (leafCount) firstLeaf = tree.getFirstLeaf();
        if (lowerCount) firstLower = tree.getFirstLower();
        if (lazy && (!std::is_same_v<BuildT, float> || lazy->count() != leafCount))
            throw std::logic_error("MarchAccel: lazy leaves of another grid");
        leafCells.assign(leafCount * 16, 0);
        leafNeighbours.assign(leafCount * 8, Neighbour{});
        lowerDist.assign(lowerCount * 2 * LowerT::SIZE, 0);
        std::vector<std::vector<CellBox>> lowerBoxes(lowerCount); // per lower node: its leaves' and tiles' boxes
        auto leaves = [&](const tbb::blocked_range<size_t>& r) {
            const AccT acc = grid.getAccessor();
            uint16_t rows[9][9];
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const LeafT* leaf = firstLeaf + i;
                nanovdb::Coord org;
                if (lazy) { // the node is not written yet
                    const auto o = lazy->origin(i);
                    org = nanovdb::Coord(o[0], o[1], o[2]);
                } else {
                    org = leaf->origin();
                }
                blockSigns(acc, org, leaf, 0.0f, rows, firstLeaf, lazy, &leafNeighbours[i * 8]);
                cellMasks(rows, &leafCells[i * 16]);
            }
        };
        auto lowers = [&](const tbb::blocked_range<size_t>& r) {
            const AccT acc = grid.getAccessor();
            uint16_t rows[9][9];
            uint64_t m[16];
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const LowerT* node = firstLower + i;
                const auto* data = node->data();
                uint16_t blocked[2][16][16] = {};
                uint16_t same[16][16];
                uniformSlots(acc, *node, same);
                for (uint32_t n = 0; n < LowerT::SIZE; ++n) {
                    bool clearPos = true, clearNeg = true;
                    if (data->isChild(n)) {
                        const LeafT* leaf = data->getChild(n);
                        const size_t li = size_t(leaf - firstLeaf);
                        if (leaf < firstLeaf || li >= leafCount || firstLeaf + li != leaf)
                            throw UserError("grid \"" + std::string(grid.shortGridName()) +
                                            "\": its NanoVDB leaves are not stored contiguously (a damaged grid; "
                                            "grid files are checked when read, vdbio/nvdb_file.h)");
                        for (int w = 0; w < 8; ++w) {
                            clearPos &= leafCells[li * 16 + w] == 0;
                            clearNeg &= leafCells[li * 16 + 8 + w] == 0;
                        }
                        mixedBoxes(node->origin().offsetBy(int(n >> 8) * 8, int((n >> 4) & 15) * 8, int(n & 15) * 8),
                                   &leafCells[li * 16], lowerBoxes[i]);
                    } else {
                        const float v = data->getValue(n);
                        const uint32_t sx = n >> 8, sy = (n >> 4) & 15, sz = n & 15;
                        if ((same[sx][sy] >> sz) & 1) { // every corner has the tile's sign
                            clearPos = !(v < 0.0f);
                            clearNeg = v < 0.0f;
                        } else {
                            const nanovdb::Coord org = node->origin().offsetBy(int(sx) * 8, int(sy) * 8, int(sz) * 8);
                            blockSigns(acc, org, nullptr, v, rows, firstLeaf, lazy);
                            cellMasks(rows, m);
                            mixedBoxes(org, m, lowerBoxes[i]);
                            for (int w = 0; w < 8; ++w) {
                                clearPos &= m[w] == 0;
                                clearNeg &= m[8 + w] == 0;
                            }
                        }
                    }
                    if (!clearPos) blocked[0][n >> 8][(n >> 4) & 15] |= uint16_t(1u << (n & 15));
                    if (!clearNeg) blocked[1][n >> 8][(n >> 4) & 15] |= uint16_t(1u << (n & 15));
                }
                for (int sg = 0; sg < 2; ++sg) slotDistances(blocked[sg], &lowerDist[(i * 2 + sg) * LowerT::SIZE]);
            }
        };
        if (threaded) {
            tbb::parallel_for(tbb::blocked_range<size_t>(0, leafCount, 256), leaves);
            tbb::parallel_for(tbb::blocked_range<size_t>(0, lowerCount, 1), lowers);
        } else {
            leaves(tbb::blocked_range<size_t>(0, leafCount));
            lowers(tbb::blocked_range<size_t>(0, lowerCount));
        }
        collectStartBoxes(grid, lowerBoxes);
    }

private:
    void collectStartBoxes(const GridT& grid, const std::vector<std::vector<CellBox>>& lowerBoxes) {
        const double invVs = 1.0 / grid.voxelSize()[0];
        const auto& root = grid.tree().root();
        startBoxesValid = double(root.background()) * invVs >= kMinLeapValueVoxels;
        if (!startBoxesValid) return;
        size_t total = 0;
        for (const auto& b : lowerBoxes) total += b.size();
        startBoxes.reserve(total);
        for (const auto& b : lowerBoxes) startBoxes.insert(startBoxes.end(), b.begin(), b.end());
        using UpperT = typename GridT::TreeType::Node2;
        auto tileBox = [&](const nanovdb::Coord& org, int dim) { // grown by one voxel
            startBoxes.push_back({org.offsetBy(-1, -1, -1), org.offsetBy(dim - 1, dim - 1, dim - 1)});
        };
        const auto* rd = root.data();
        for (uint32_t k = 0; k < rd->mTableSize; ++k) {
            const auto* tile = rd->tile(k);
            if (!tile->isChild()) {
                if (std::abs(double(tile->value)) * invVs < kMinLeapValueVoxels) tileBox(tile->origin(), int(UpperT::DIM));
                continue;
            }
            const UpperT* up = rd->getChild(tile);
            const auto* ud = up->data();
            for (uint32_t n = 0; n < UpperT::SIZE; ++n) {
                if (ud->isChild(n) || std::abs(double(ud->getValue(n))) * invVs >= kMinLeapValueVoxels) continue;
                tileBox(up->offsetToGlobalCoord(n), int(LowerT::DIM));
            }
        }
    }
};

} // namespace dmap::detail
