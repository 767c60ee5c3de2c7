// validateNanoGrid: see nano_validate.h. The layout is NanoVDB 32.4's
// (nanovdb/NanoVDB.h): GridData, TreeData, RootData and its tiles, then the
// upper, lower and leaf node arrays, in that order, each node 32-byte aligned.
#include "core/grid/nano_validate.h"

#include "core/base/errors.h"
#include "core/grid/nanovdb_layout.h"

#include <nanovdb/util/GridChecksum.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

namespace dmap {
namespace {

constexpr uint64_t kAlign = NANOVDB_DATA_ALIGNMENT;

class Walk {
public:
    Walk(const uint8_t* base, uint64_t size, const NanoSource& where) : base_(base), size_(size), where_(where) {}

    [[noreturn]] void fail(const std::string& what, uint64_t offset) const {
        std::string grid = "grid " + std::to_string(where_.gridIndex);
        if (name_) grid += " (\"" + std::string(name_) + "\")";
        throw UserError(where_.source + ": damaged NanoVDB file: " + grid + ": " + what + ", at byte " +
                        std::to_string(where_.fileOffset + offset) +
                        "; a NanoVDB 32 float, Fp16 or Fp8 grid as dmap convert writes it was expected");
    }
    /// `bytes` bytes at `offset` lie inside the grid.
    void inside(uint64_t offset, uint64_t bytes, const std::string& what) const {
        if (offset > size_ || bytes > size_ - offset)
            fail(what + " (" + std::to_string(bytes) + " bytes) ends past the grid's " + std::to_string(size_) + " bytes",
                 std::min(offset, size_));
    }
    template <class T> const T* at(uint64_t offset) const { return reinterpret_cast<const T*>(base_ + offset); }
    uint64_t offsetOf(const void* p) const { return uint64_t(static_cast<const uint8_t*>(p) - base_); }
    void setName(const char* n) { name_ = n; }

private:
    const uint8_t* base_;
    uint64_t size_;
    const NanoSource& where_;
    const char* name_ = nullptr;
};

std::string coordStr(const nanovdb::Coord& c) {
    return "(" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " + std::to_string(c[2]) + ")";
}

/// One node array of a level: where it is, how many, which were reached from the
/// root and the origin each must have.
struct Level {
    uint64_t offset = 0, count = 0, nodeBytes = 0;
    std::vector<nanovdb::Coord> origin;
    std::vector<uint8_t> reached;
    const char* name = "";

    /// The node of this level a child offset (relative to `fromOffset`) points at.
    uint64_t childIndex(const Walk& w, uint64_t fromOffset, int64_t rel, const nanovdb::Coord& expected, uint64_t at) {
        constexpr int64_t kFar = int64_t(1) << 62; // (no grid is this large: the sum below cannot overflow)
        const int64_t target = rel > -kFar && rel < kFar ? int64_t(fromOffset) + rel : -1;
        if (target < int64_t(offset) || uint64_t(target) >= offset + count * nodeBytes)
            w.fail(std::string("child offset ") + std::to_string(rel) + " points outside the " + std::to_string(count) + " " +
                       name + " nodes",
                   at);
        const uint64_t d = uint64_t(target) - offset;
        if (d % nodeBytes != 0)
            w.fail(std::string("child offset ") + std::to_string(rel) + " points inside a " + name + " node, not at one", at);
        const uint64_t i = d / nodeBytes;
        if (reached[i]) w.fail(std::string(name) + " node " + std::to_string(i) + " is the child of two slots", at);
        reached[i] = 1;
        origin[i] = expected;
        return i;
    }
};

bool finite(float v) { return std::isfinite(v); }

/// An internal node's children and tiles; `child` is the level below.
template <class NodeT>
void walkInternal(const Walk& w, Level& self, Level& child, uint64_t i) {
    using DataT = typename NodeT::DataType;
    const uint64_t off = self.offset + i * self.nodeBytes;
    const auto* d = w.at<DataT>(off);
    if (!self.reached[i]) w.fail(std::string(self.name) + " node " + std::to_string(i) + " is not reached from the root", off);
    const nanovdb::Coord org = d->mBBox[0] & ~NodeT::MASK;
    if (org != self.origin[i])
        w.fail(std::string(self.name) + " node " + std::to_string(i) + " has origin " + coordStr(org) + " in a slot of origin " +
                   coordStr(self.origin[i]),
               off);
    const nanovdb::Coord& hi = d->mBBox[1];
    const int32_t dim = int32_t(NodeT::DIM);
    for (int a = 0; a < 3; ++a)
        if (hi[a] >= d->mBBox[0][a] && hi[a] - org[a] >= dim) // (an empty box is allowed: no active values)
            w.fail(std::string(self.name) + " node " + std::to_string(i) + " has a bounding box past its extent", off);
    for (uint32_t n = 0; n < NodeT::SIZE; ++n) {
        const bool isChild = d->mChildMask.isOn(n);
        if (isChild && d->mValueMask.isOn(n))
            w.fail(std::string(self.name) + " node " + std::to_string(i) + " slot " + std::to_string(n) +
                       " is both a child and an active tile",
                   off);
        const uint64_t slotOff = off + w.offsetOf(&d->mTable[n]) - w.offsetOf(d);
        if (isChild) {
            const nanovdb::Coord ijk = NodeT::OffsetToLocalCoord(n);
            const nanovdb::Coord expected = org + nanovdb::Coord(ijk[0] << NodeT::ChildNodeType::TOTAL,
                                                                 ijk[1] << NodeT::ChildNodeType::TOTAL,
                                                                 ijk[2] << NodeT::ChildNodeType::TOTAL);
            child.childIndex(w, off, d->mTable[n].child, expected, slotOff);
        }
    }
}

template <class LeafT>
void walkLeaf(const Walk& w, const Level& leaves, uint64_t i) {
    const uint64_t off = leaves.offset + i * leaves.nodeBytes;
    const auto* d = w.at<typename LeafT::DataType>(off);
    if (!leaves.reached[i]) w.fail("leaf " + std::to_string(i) + " is not reached from the root", off);
    const nanovdb::Coord org = d->mBBoxMin & ~LeafT::MASK;
    if (org != leaves.origin[i])
        w.fail("leaf " + std::to_string(i) + " has origin " + coordStr(org) + " in a slot of origin " + coordStr(leaves.origin[i]),
               off);
    for (int a = 0; a < 3; ++a)
        if ((d->mBBoxMin[a] & int32_t(LeafT::MASK)) + int32_t(d->mBBoxDif[a]) >= int32_t(LeafT::DIM))
            w.fail("leaf " + std::to_string(i) + " has a bounding box past its extent", off);
    using BuildT = typename LeafT::BuildType;
    // (NaN and infinite values are named by describeNonFinite, core/grid/nano_handle.h,
    // once the structure is known to be sound.)
    if constexpr (!std::is_same_v<BuildT, float>) {
        // Quantised: value = code * quantum + minimum, for codes up to 2^bits - 1.
        const float top = float((1u << d->bitWidth()) - 1u);
        if (finite(d->mMinimum) && finite(d->mQuantum) && !finite(d->mMinimum + top * d->mQuantum))
            w.fail("leaf " + std::to_string(i) + " has a non-finite quantisation (minimum " + std::to_string(d->mMinimum) +
                       ", quantum " + std::to_string(d->mQuantum) + ")",
                   off);
    }
}

template <class BuildT>
void walkTree(Walk& w, uint64_t size) {
    using GridT = nanovdb::NanoGrid<BuildT>;
    using TreeT = nanovdb::NanoTree<BuildT>;
    using RootT = nanovdb::NanoRoot<BuildT>;
    using UpperT = nanovdb::NanoUpper<BuildT>;
    using LowerT = nanovdb::NanoLower<BuildT>;
    using LeafT = nanovdb::NanoLeaf<BuildT>;
    using RootDataT = typename RootT::DataType;
    using TileT = typename RootDataT::Tile;

    const uint64_t treeOff = sizeof(nanovdb::GridData);
    const auto* td = w.at<nanovdb::TreeData<3>>(treeOff);
    static_assert(sizeof(nanovdb::TreeData<3>) == sizeof(TreeT), "TreeData layout");

    // The root and its tile table.
    const uint64_t rootOff = treeOff + td->mNodeOffset[3];
    if (td->mNodeOffset[3] < sizeof(nanovdb::TreeData<3>) || td->mNodeOffset[3] > size || rootOff % kAlign)
        w.fail("root offset " + std::to_string(td->mNodeOffset[3]) + " is not a 32-byte aligned place after the tree",
               treeOff + offsetof(nanovdb::TreeData<3>, mNodeOffset[3]));
    w.inside(rootOff, sizeof(RootDataT), "the root node");
    const auto* rd = w.at<RootDataT>(rootOff);
    const uint64_t tableBytes = uint64_t(rd->mTableSize) * sizeof(TileT);
    w.inside(rootOff + sizeof(RootDataT), tableBytes, "the root's table of " + std::to_string(rd->mTableSize) + " tiles");
    const uint64_t rootEnd = rootOff + sizeof(RootDataT) + tableBytes;

    // The node arrays: upper, lower, leaf, in this order after the root.
    Level up, lo, lf;
    up.name = "upper";
    lo.name = "lower";
    lf.name = "leaf";
    up.nodeBytes = UpperT::memUsage();
    lo.nodeBytes = LowerT::memUsage();
    lf.nodeBytes = LeafT::DataType::memUsage();
    uint64_t prevEnd = rootEnd;
    Level* levels[3] = {&up, &lo, &lf};
    for (int k = 0; k < 3; ++k) {
        Level& L = *levels[k];
        const int level = 2 - k;
        L.count = td->mNodeCount[level];
        if (L.count == 0) { // (NanoVDB still forms the first node's address: it must lie in the grid)
            if (td->mNodeOffset[level] > size - treeOff)
                w.fail(std::string("the ") + L.name + " node offset " + std::to_string(td->mNodeOffset[level]) +
                           " (of no nodes) lies outside the grid",
                       treeOff + 8 * uint64_t(level));
            continue;
        }
        L.offset = treeOff + td->mNodeOffset[level];
        if (td->mNodeOffset[level] > size || L.offset % kAlign)
            w.fail(std::string("the ") + L.name + " node offset " + std::to_string(td->mNodeOffset[level]) +
                       " is not 32-byte aligned inside the grid",
                   treeOff + 8 * uint64_t(level));
        if (L.offset < prevEnd)
            w.fail(std::string("the ") + L.name + " nodes start at byte " + std::to_string(L.offset) +
                       ", inside the nodes before them (which end at " + std::to_string(prevEnd) + ")",
                   treeOff + 8 * uint64_t(level));
        w.inside(L.offset, L.count * L.nodeBytes, std::to_string(L.count) + " " + L.name + " nodes");
        prevEnd = L.offset + L.count * L.nodeBytes;
        L.origin.resize(L.count);
        L.reached.assign(L.count, 0);
    }

    // Root tiles: keys in range and unique, children on upper nodes.
    std::vector<uint64_t> keys;
    keys.reserve(rd->mTableSize);
    const auto* tiles = w.at<TileT>(rootOff + sizeof(RootDataT));
    for (uint32_t t = 0; t < rd->mTableSize; ++t) {
        const TileT& tile = tiles[t];
        const uint64_t tileOff = rootOff + sizeof(RootDataT) + uint64_t(t) * sizeof(TileT);
        constexpr uint64_t kField = (uint64_t(1) << 21) - 1, kTopBit = uint64_t(1) << 20;
        // A key of in-range coordinates: each 21-bit field is uint32(coordinate) >> 12.
        if ((tile.key >> 63) || ((tile.key >> 42) & kField & kTopBit) || ((tile.key >> 21) & kField & kTopBit) ||
            (tile.key & kField & kTopBit))
            w.fail("root tile " + std::to_string(t) + " has a key outside the coordinate range", tileOff);
        const nanovdb::Coord org = tile.origin();
        for (int a = 0; a < 3; ++a)
            if (org[a] < -kIndexLimit || org[a] > kIndexLimit - int32_t(UpperT::DIM))
                w.fail("root tile " + std::to_string(t) + " at " + coordStr(org) + " lies outside the index range [-2^30, 2^30)",
                       tileOff);
        keys.push_back(tile.key);
        if (tile.child != 0) {
            up.childIndex(w, rootOff, tile.child, org, tileOff);
        }
    }
    std::sort(keys.begin(), keys.end());
    if (std::adjacent_find(keys.begin(), keys.end()) != keys.end()) w.fail("two root tiles have the same key", rootOff);
    const auto& rb = rd->mBBox;
    for (int a = 0; a < 3; ++a)
        if (rb[0][a] <= rb[1][a] && (rb[0][a] < -kIndexLimit || rb[1][a] >= kIndexLimit))
            w.fail("the root's bounding box " + coordStr(rb[0]) + " - " + coordStr(rb[1]) + " lies outside the index range",
                   rootOff);

    // Each level in order: a node is checked once its parent has been.
    for (uint64_t i = 0; i < up.count; ++i) walkInternal<UpperT>(w, up, lo, i);
    for (uint64_t i = 0; i < lo.count; ++i) walkInternal<LowerT>(w, lo, lf, i);
    for (uint64_t i = 0; i < lf.count; ++i) walkLeaf<LeafT>(w, lf, i);

    // NanoVDB's checksum, in the mode the grid carries (none, partial or full).
    const auto* grid = w.at<GridT>(0);
    const nanovdb::GridChecksum stored(grid->checksum());
    if (!stored.isEmpty() && !nanovdb::validateChecksum(*grid, nanovdb::ChecksumMode::Full))
        w.fail(std::string("the checksum does not match the grid (") +
                   (stored.mode() == nanovdb::ChecksumMode::Full ? "full" : "partial") + " checksum)",
               offsetof(nanovdb::GridData, mChecksum));
}

} // namespace

void validateNanoGrid(const void* data, uint64_t bytes, const NanoSource& where) {
    const auto* base = static_cast<const uint8_t*>(data);
    Walk w(base, bytes, where);
    if (reinterpret_cast<uintptr_t>(data) % kAlign) throw std::logic_error("validateNanoGrid: unaligned buffer");
    const uint64_t head = sizeof(nanovdb::GridData) + sizeof(nanovdb::TreeData<3>);
    if (bytes < head) w.fail("the grid holds " + std::to_string(bytes) + " bytes, fewer than its header's " + std::to_string(head), 0);
    const auto* gd = w.at<nanovdb::GridData>(0);
    if (gd->mMagic != NANOVDB_MAGIC_NUMBER) w.fail("no NanoVDB magic number", 0);
    if (gd->mVersion.getMajor() != NANOVDB_MAJOR_VERSION_NUMBER)
        w.fail("NanoVDB version " + std::to_string(gd->mVersion.getMajor()) + "." + std::to_string(gd->mVersion.getMinor()) +
                   ", not " + std::to_string(NANOVDB_MAJOR_VERSION_NUMBER) + ".x",
               offsetof(nanovdb::GridData, mVersion));
    if (gd->mGridSize != bytes)
        w.fail("the grid says it holds " + std::to_string(gd->mGridSize) + " bytes, the file " + std::to_string(bytes),
               offsetof(nanovdb::GridData, mGridSize));
    if (gd->mGridIndex != 0 || gd->mGridCount != 1)
        w.fail("grid index " + std::to_string(gd->mGridIndex) + " of " + std::to_string(gd->mGridCount) +
                   " in its buffer; one grid per buffer expected",
               offsetof(nanovdb::GridData, mGridIndex));
    if (!std::memchr(gd->mGridName, 0, nanovdb::GridData::MaxNameSize))
        w.fail("the grid name has no end", offsetof(nanovdb::GridData, mGridName));
    w.setName(gd->mGridName);
    if (gd->mFlags & uint32_t(nanovdb::GridFlags::HasLongGridName))
        w.fail("a grid name of 256 characters or more (kept in blind data, which dmap does not read)",
               offsetof(nanovdb::GridData, mFlags));
    if (uint32_t(gd->mGridClass) >= uint32_t(nanovdb::GridClass::End))
        w.fail("unknown grid class " + std::to_string(uint32_t(gd->mGridClass)), offsetof(nanovdb::GridData, mGridClass));
    for (int k = 0; k < 9; ++k)
        if (!std::isfinite(gd->mMap.mMatD[k]) || !std::isfinite(gd->mMap.mInvMatD[k]) || !std::isfinite(gd->mMap.mMatF[k]) ||
            !std::isfinite(gd->mMap.mInvMatF[k]))
            w.fail("the index-to-world map is not finite", offsetof(nanovdb::GridData, mMap));
    for (int k = 0; k < 3; ++k)
        if (!std::isfinite(gd->mMap.mVecD[k]) || !std::isfinite(gd->mMap.mVecF[k]))
            w.fail("the index-to-world map is not finite", offsetof(nanovdb::GridData, mMap));
    const double* m = gd->mMap.mMatD;
    const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
    if (!(std::abs(det) > 1e-300) || !std::isfinite(det))
        w.fail("the index-to-world map is singular", offsetof(nanovdb::GridData, mMap));
    for (int k = 0; k < 3; ++k)
        if (!(gd->mVoxelSize[k] > 0) || !std::isfinite(gd->mVoxelSize[k]))
            w.fail("voxel size " + std::to_string(gd->mVoxelSize[k]) + " is not a positive finite number",
                   offsetof(nanovdb::GridData, mVoxelSize));
    switch (gd->mGridType) {
    case nanovdb::GridType::Float: walkTree<float>(w, bytes); break;
    case nanovdb::GridType::Fp16: walkTree<nanovdb::Fp16>(w, bytes); break;
    case nanovdb::GridType::Fp8: walkTree<nanovdb::Fp8>(w, bytes); break;
    default:
        w.fail("value type " +
                   (uint32_t(gd->mGridType) < uint32_t(nanovdb::GridType::End) ? std::string(nanovdb::toStr(gd->mGridType))
                                                                              : "code " + std::to_string(uint32_t(gd->mGridType))) +
                   "; dmap reads float, Fp16 and Fp8 grids",
               offsetof(nanovdb::GridData, mGridType));
    }
}

} // namespace dmap
