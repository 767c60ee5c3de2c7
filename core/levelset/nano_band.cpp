// nano_band.cpp: the analytic band straight into a NanoVDB buffer (nano_band.h).
// Node layout and leaf encoding follow nanovdb/util/OpenToNanoVDB.h (initHandle,
// processLeafs, processNodes, processRoot, processTree, processGrid) field by
// field; statistics and checksum are NanoVDB's own (gridStats, updateChecksum).
#include "core/levelset/nano_band.h"

#include "core/base/errors.h"
#include "core/base/huge_pages.h"
#include "core/grid/nanovdb_layout.h"
#include "core/levelset/band_fill.h"

#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/DitherLUT.h>
#include <nanovdb/util/GridChecksum.h>
#include <nanovdb/util/GridStats.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <map>
#include <type_traits>

namespace dmap {
namespace {

using namespace band;

/// A 128^3 block of the band that becomes a lower node: its first leaf (index in
/// the grid's leaf array), its upper node and slot there.
struct LowerPlan {
    size_t node1 = 0;     ///< index into BandPlan::node1Band
    uint64_t firstLeaf = 0;
    uint32_t upper = 0, slot = 0;
};

/// The first pass' sink: every leaf fillNode1 samples goes into one scratch leaf
/// (the pass only counts what it keeps, in Node1Result).
struct CountSink {
    float background = 0.0f;
    LeafT scratch;
    LeafT* begin(const Coord& lo) {
        scratch.setOrigin(lo);
        scratch.fill(background, false);
        return &scratch;
    }
    void end(LeafT&, bool) {}
};

/// The second pass' sink: encodes every kept leaf into its slot of the NanoVDB
/// leaf array (processLeafs), enters it in its lower node and measures it.
template <typename BuildT>
struct EncodeSink : CountSink { // begin(): the same scratch leaf
    using NLeaf = nanovdb::NanoLeaf<BuildT>;
    using NLower = nanovdb::NanoLower<BuildT>;
    const AnalyticSdf* sdf = nullptr;
    openvdb::Mat4d indexToWorld;
    double vs = 1.0;
    NLeaf* leaves = nullptr; ///< the grid's leaf array
    NLower* lower = nullptr; ///< the node the leaves enter
    uint64_t next = 0;       ///< next leaf index
    ErrorPartial* parts = nullptr;
    nanovdb::DitherLUT* lut = nullptr; // its operator() is not const
    uint64_t limit = 0;      ///< one past this node's last leaf (the first pass' count)
    void end(LeafT& leaf, bool keep) {
        if (!keep) return;
        if (next >= limit) throw std::logic_error("sampleNarrowBandNano: the second pass keeps more leaves than the first");
        NLeaf* nano = leaves + next;
        auto* d = nano->data();
        std::memset(static_cast<void*>(d), 0, sizeof(NLeaf));
        d->setOrigin(leaf.origin());
        std::memcpy(static_cast<void*>(&d->mValueMask), &leaf.getValueMask(), sizeof(d->mValueMask));
        const float* src = leaf.buffer().data();
        if constexpr (std::is_same_v<BuildT, float>) {
            std::memcpy(d->mValues, src, sizeof(float) * LeafT::NUM_VOXELS);
        } else { // processLeafs<Fp8, Fp16>: per leaf min + code * quantum, rounded (no dithering)
            using ArrayT = typename NLeaf::DataType::ArrayType;
            using FloatT = std::conditional_t<(NLeaf::DataType::bitWidth() >= 16), double, float>;
            float min = std::numeric_limits<float>::max(), max = -min;
            for (int i = 0; i < 512; ++i) {
                if (src[i] < min) min = src[i];
                if (src[i] > max) max = src[i];
            }
            d->init(min, max, NLeaf::DataType::bitWidth());
            const FloatT encode = FloatT((1 << NLeaf::DataType::bitWidth()) - 1) / (max - min);
            auto* code = reinterpret_cast<ArrayT*>(d->mCode);
            for (int i = 0; i < 512; ++i) code[i] = ArrayT(encode * (src[i] - min) + (*lut)(i));
        }
        const openvdb::Index slot = NLower::CoordToOffset(nanovdb::Coord(leaf.origin().x(), leaf.origin().y(), leaf.origin().z()));
        lower->data()->mChildMask.setOn(slot); // before setChild, which asserts it
        lower->data()->setChild(slot, nano);
        // What measureNanoError reports: the stored value against the exact distance.
        ErrorPartial p;
        for (auto it = leaf.getValueMask().beginOn(); it; ++it) {
            const openvdb::Coord ijk = leaf.offsetToGlobalCoord(it.pos());
            const Vec3d w = indexToWorld.transform(Vec3d(ijk.x(), ijk.y(), ijk.z()));
            p.add(std::abs(double(nano->getValue(uint32_t(it.pos()))) - sdf->distance(w)) / vs);
        }
        parts[next] = p;
        ++next;
    }
};

template <typename BuildT>
NanoHandle build(const AnalyticSdf& sdf, double vs, double halfWidth, const std::string& name, bool threaded,
                 BandStats* statsOut, ErrorStats* storedOut) {
    using NGrid = nanovdb::NanoGrid<BuildT>;
    using NTree = nanovdb::NanoTree<BuildT>;
    using NRoot = nanovdb::NanoRoot<BuildT>;
    using NUpper = nanovdb::NanoUpper<BuildT>;
    using NLower = nanovdb::NanoLower<BuildT>;
    using NLeaf = nanovdb::NanoLeaf<BuildT>;

    const BBoxd wb = sdf.bounds(); // validated by sampleNarrowBandNano
    const double band = halfWidth * vs;
    const float background = float(band);

    // Pass 1: every 128^3 block's leaves counted (values dropped).
    const BandPlan plan = planBand(sdf, wb, vs, halfWidth);
    std::vector<Node1Result> results(plan.node1Band.size());
    auto run = [&](size_t n, auto&& body) {
        if (threaded)
            tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1), [&](const tbb::blocked_range<size_t>& r) {
                for (size_t i = r.begin(); i != r.end(); ++i) body(i);
            });
        else
            for (size_t i = 0; i < n; ++i) body(i);
    };
    run(results.size(), [&](size_t i) {
        CountSink sink;
        sink.background = background;
        fillNode1(sdf, plan.node1Band[i], vs, band, background, false, results[i], sink);
    });
    BandStats st;
    st.insideVoxels = plan.insideFromTiles;
    st.evaluations = plan.evaluations;
    st.tiles = plan.tiles.size();
    for (const Node1Result& r : results) {
        st.insideVoxels += r.inside;
        st.evaluations += r.evaluations;
        st.activeVoxels += r.active;
        st.leafNodes += r.leaves;
        st.tiles += r.leafTiles.size();
    }
    const bool empty = st.insideVoxels == 0; // sampleNarrowBand clears such a tree

    // The topology, in OpenVDB's tree order: the root table sorted by origin,
    // each node's children by offset (the scan's order already; sorted to be sure).
    std::map<std::array<int, 3>, uint32_t> upperIndex; // origin -> upper node, sorted as the root table
    std::vector<std::pair<int, Coord>> rootTiles, upperTiles; // level 3 and level 2 interior tiles
    std::vector<LowerPlan> lowers;
    auto upperOrigin = [](const Coord& c) { return c & ~(kNode2Dim - 1); };
    auto key = [](const Coord& c) { return std::array<int, 3>{c.x(), c.y(), c.z()}; };
    if (!empty) {
        for (const auto& t : plan.tiles) {
            if (t.first == 3) rootTiles.push_back(t);
            else upperIndex.emplace(key(upperOrigin(t.second)), 0), upperTiles.push_back(t);
        }
        for (size_t i = 0; i < results.size(); ++i)
            if (results[i].leaves > 0 || !results[i].leafTiles.empty()) {
                lowers.push_back(LowerPlan{i, 0, 0, 0});
                upperIndex.emplace(key(upperOrigin(plan.node1Band[i])), 0);
            }
    }
    uint32_t u = 0;
    for (auto& e : upperIndex) e.second = u++;
    for (LowerPlan& l : lowers) {
        const Coord o = plan.node1Band[l.node1];
        l.upper = upperIndex.at(key(upperOrigin(o)));
        l.slot = uint32_t(NUpper::CoordToOffset(nanovdb::Coord(o.x(), o.y(), o.z())));
    }
    std::stable_sort(lowers.begin(), lowers.end(),
                     [](const LowerPlan& a, const LowerPlan& b) { return a.upper != b.upper ? a.upper < b.upper : a.slot < b.slot; });
    uint64_t leafCount = 0;
    for (LowerPlan& l : lowers) {
        l.firstLeaf = leafCount;
        leafCount += results[l.node1].leaves;
    }

    // initHandle's layout: grid, tree, root, upper nodes, lower nodes, leaves.
    const uint32_t tableSize = uint32_t(upperIndex.size() + rootTiles.size());
    const uint64_t oTree = NGrid::memUsage(), oRoot = oTree + NTree::memUsage(), oUpper = oRoot + NRoot::memUsage(tableSize);
    const uint64_t oLower = oUpper + upperIndex.size() * NUpper::memUsage(), oLeaf = oLower + lowers.size() * NLower::memUsage();
    const uint64_t total = oLeaf + leafCount * sizeof(NLeaf);
    checkMemoryBudget(double(total) + double(leafCount) * sizeof(ErrorPartial),
                      "the NanoVDB grid of " + sdf.describe() + " at voxel size " + std::to_string(vs) + " (" +
                          formatBytes(double(total)) + ")");
    NanoHandle handle(nanovdb::HostBuffer::create(total));
    uint8_t* base = handle.data();
    adviseHugePages(base, total);
    auto upperAt = [&](size_t i) { return reinterpret_cast<NUpper*>(base + oUpper + i * NUpper::memUsage()); };
    auto lowerAt = [&](size_t i) { return reinterpret_cast<NLower*>(base + oLower + i * NLower::memUsage()); };
    NLeaf* leaves = reinterpret_cast<NLeaf*>(base + oLeaf);

    // Pass 2: each lower node's leaves sampled again and encoded (processLeafs),
    // then the node (processNodes: masks, children, tile values).
    const openvdb::Mat4d indexToWorld =
        openvdb::math::Transform::createLinearTransform(vs)->baseMap()->getAffineMap()->getMat4();
    nanovdb::DitherLUT lut(false);
    std::vector<ErrorPartial> parts(leafCount);
    run(lowers.size(), [&](size_t i) {
        const LowerPlan& l = lowers[i];
        const Coord o = plan.node1Band[l.node1];
        NLower* node = lowerAt(i);
        auto* d = node->data();
        std::memset(static_cast<void*>(d), 0, NLower::memUsage());
        d->setOrigin(o);
        for (uint32_t n = 0; n < NLower::SIZE; ++n) d->setValue(n, background);
        for (const Coord& t : results[l.node1].leafTiles)
            d->setValue(NLower::CoordToOffset(nanovdb::Coord(t.x(), t.y(), t.z())), -background);
        EncodeSink<BuildT> sink;
        sink.background = background;
        sink.sdf = &sdf;
        sink.indexToWorld = indexToWorld;
        sink.vs = vs;
        sink.leaves = leaves;
        sink.lower = node;
        sink.next = l.firstLeaf;
        sink.limit = l.firstLeaf + results[l.node1].leaves;
        sink.parts = parts.data();
        sink.lut = &lut;
        Node1Result again;
        fillNode1(sdf, o, vs, band, background, false, again, sink);
        if (sink.next != l.firstLeaf + results[l.node1].leaves)
            throw std::logic_error("sampleNarrowBandNano: the second pass kept other leaves than the first");
    });
    std::vector<std::vector<uint32_t>> lowersOf(upperIndex.size());
    for (size_t i = 0; i < lowers.size(); ++i) lowersOf[lowers[i].upper].push_back(uint32_t(i));
    std::vector<std::vector<Coord>> tilesOf(upperIndex.size());
    for (const auto& t : upperTiles) tilesOf[upperIndex.at(key(upperOrigin(t.second)))].push_back(t.second);
    for (const auto& [k, i] : upperIndex) {
        NUpper* node = upperAt(i);
        auto* d = node->data();
        std::memset(static_cast<void*>(d), 0, NUpper::memUsage());
        d->setOrigin(Coord(k[0], k[1], k[2]));
        for (uint32_t n = 0; n < NUpper::SIZE; ++n) d->setValue(n, background);
        for (const Coord& t : tilesOf[i]) d->setValue(NUpper::CoordToOffset(nanovdb::Coord(t.x(), t.y(), t.z())), -background);
        for (uint32_t li : lowersOf[i]) {
            d->mChildMask.setOn(lowers[li].slot); // before setChild, which asserts it
            d->setChild(lowers[li].slot, lowerAt(li));
        }
    }

    // processRoot: the table in OpenVDB's std::map order (children and tiles together).
    auto* rd = reinterpret_cast<NRoot*>(base + oRoot)->data();
    std::memset(static_cast<void*>(rd), 0, NRoot::memUsage(tableSize));
    rd->mBackground = background;
    rd->mMinimum = rd->mMaximum = background;
    rd->mBBox.min() = nanovdb::Coord::max();
    rd->mBBox.max() = nanovdb::Coord::min();
    std::map<std::array<int, 3>, int64_t> table; // origin -> upper index, or -1: an interior tile
    for (const auto& [k, i] : upperIndex) table.emplace(k, int64_t(i));
    for (const auto& t : rootTiles) table.emplace(key(t.second), -1);
    for (const auto& [k, i] : table) {
        auto* tile = rd->tile(rd->mTableSize++);
        const nanovdb::Coord c(k[0], k[1], k[2]);
        if (i >= 0) tile->setChild(c, upperAt(size_t(i)), rd);
        else tile->setValue(c, false, -background);
    }

    // processTree: no active tiles; the active voxels are the leaves'.
    auto* td = reinterpret_cast<NTree*>(base + oTree)->data();
    std::memset(static_cast<void*>(td), 0, NTree::memUsage());
    td->setRoot(reinterpret_cast<NRoot*>(base + oRoot));
    td->setFirstNode(upperIndex.empty() ? nullptr : upperAt(0));
    td->setFirstNode(lowers.empty() ? nullptr : lowerAt(0));
    td->setFirstNode(leafCount == 0 ? nullptr : leaves);
    td->mNodeCount[0] = uint32_t(leafCount);
    td->mNodeCount[1] = uint32_t(lowers.size());
    td->mNodeCount[2] = uint32_t(upperIndex.size());
    td->mVoxelCount = empty ? 0 : st.activeVoxels;

    // processGrid.
    auto* gd = reinterpret_cast<NGrid*>(base)->data();
    std::memset(static_cast<void*>(gd), 0, NGrid::memUsage());
    gd->mMagic = NANOVDB_MAGIC_NUMBER;
    gd->mVersion = nanovdb::Version();
    gd->mFlags = static_cast<uint32_t>(nanovdb::GridFlags::IsBreadthFirst);
    gd->mGridIndex = 0;
    gd->mGridCount = 1;
    gd->mGridSize = total;
    std::strncpy(gd->mGridName, name.c_str(), nanovdb::GridData::MaxNameSize - 1);
    if (name.size() >= nanovdb::GridData::MaxNameSize) gd->setLongGridNameOn();
    gd->mWorldBBox = nanovdb::BBox<nanovdb::Vec3R>();
    gd->mGridClass = nanovdb::GridClass::LevelSet;
    gd->mGridType = std::is_same_v<BuildT, float> ? nanovdb::GridType::Float
                    : std::is_same_v<BuildT, nanovdb::Fp16> ? nanovdb::GridType::Fp16 : nanovdb::GridType::Fp8;
    gd->mVoxelSize = nanovdb::Vec3R(vs);
    gd->mMap.set(indexToWorld, indexToWorld.inverse(), 1.0);

    auto* grid = reinterpret_cast<NGrid*>(base);
    nanovdb::gridStats(*grid, nanovdb::StatsMode::Default);
    nanovdb::updateChecksum(*grid, nanovdb::ChecksumMode::Default);

    if (empty) st = BandStats{0, 0, 0, 0, st.evaluations};
    if (statsOut) *statsOut = st;
    if (storedOut) *storedOut = combinePartials(parts);
    return handle;
}

} // namespace

double estimateNanoBandBytes(double area, double vs, double halfWidth, Encoding e) {
    // As estimateBandBytes: the band's voxels, leaves partly filled (factor 3), at
    // the encoding's leaf bytes per voxel.
    const double perVoxel = e == Encoding::Fp8 ? double(sizeof(nanovdb::NanoLeaf<nanovdb::Fp8>)) / 512.0
                            : e == Encoding::Fp16 ? double(sizeof(nanovdb::NanoLeaf<nanovdb::Fp16>)) / 512.0
                                                  : double(sizeof(nanovdb::NanoLeaf<float>)) / 512.0;
    const double voxels = area / (vs * vs) * (2.0 * halfWidth + 1.0);
    return voxels * perVoxel * 3.0 + 1.0e6;
}

NanoHandle sampleNarrowBandNano(const AnalyticSdf& sdf, double vs, double halfWidth, Encoding e, const std::string& name,
                                bool threaded, BandStats* stats, ErrorStats* stored) {
    validateBandRequest(sdf.bounds(), vs, halfWidth); // a bad voxel size is a UserError, not an inf estimate
    checkMemoryBudget(estimateNanoBandBytes(sdf.surfaceArea(), vs, halfWidth, e),
                      "the " + std::string(toString(e)) + " NanoVDB narrow band of " + sdf.describe() + " at voxel size " +
                          std::to_string(vs));
    switch (e) {
    case Encoding::Float: return build<float>(sdf, vs, halfWidth, name, threaded, stats, stored);
    case Encoding::Fp16: return build<nanovdb::Fp16>(sdf, vs, halfWidth, name, threaded, stats, stored);
    case Encoding::Fp8: return build<nanovdb::Fp8>(sdf, vs, halfWidth, name, threaded, stats, stored);
    case Encoding::Half: break;
    }
    throw UserError("encoding half exists only in .vdb files; for .nvdb use float, fp16 or fp8");
}

} // namespace dmap
