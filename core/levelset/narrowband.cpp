#include "core/levelset/narrowband.h"

#include "core/base/errors.h"

#include "core/levelset/band_fill.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <vector>

namespace dmap {
namespace {

using namespace band;

/// Keeps each leaf fillNode1 keeps, as a tree leaf.
struct TreeLeafSink {
    float background = 0.0f;
    std::vector<std::unique_ptr<LeafT>> leaves;
    std::unique_ptr<LeafT> open;
    LeafT* begin(const Coord& lo) {
        open = std::make_unique<LeafT>(lo, background, false);
        return open.get();
    }
    void end(LeafT&, bool keep) {
        if (keep) leaves.push_back(std::move(open));
        open.reset();
    }
};

} // namespace

double estimateBandBytes(double area, double vs, double halfWidth) {
    // Active voxels ~ area * 2 * band / voxel volume; leaves are partly filled, and
    // a leaf costs ~4.2 bytes per voxel (values + masks), so a factor 3 of slack.
    const double voxels = area / (vs * vs) * (2.0 * halfWidth + 1.0);
    return voxels * 4.2 * 3.0 + 1.0e6;
}

void validateBandRequest(const BBoxd& b, double vs, double halfWidth) {
    if (!(std::isfinite(vs) && vs > 0.0)) {
        std::ostringstream s;
        s << "voxel size " << vs << " is invalid; it must be a finite number > 0 (world units)";
        throw UserError(s.str());
    }
    if (!(std::isfinite(halfWidth) && halfWidth >= 0.5 && halfWidth <= 256.0)) {
        std::ostringstream s;
        s << "half-width " << halfWidth << " is invalid; it must lie in [0.5, 256] voxels";
        throw UserError(s.str());
    }
    for (int i = 0; i < 3; ++i) {
        const double m = std::max(std::abs(b.min()[i]), std::abs(b.max()[i])) / vs + halfWidth;
        if (!(m < kMaxIndex)) {
            std::ostringstream s;
            s << "the shape reaches " << m << " voxels from the origin at voxel size " << vs
              << "; index coordinates must stay below " << kMaxIndex
              << " (use a larger voxel size)";
            throw UserError(s.str());
        }
    }
}

openvdb::FloatGrid::Ptr sampleNarrowBand(const AnalyticSdf& sdf, double vs, double halfWidth,
                                         bool threaded, BandStats* stats, bool half) {
    const BBoxd wb = sdf.bounds();
    validateBandRequest(wb, vs, halfWidth);
    checkMemoryBudget(estimateBandBytes(sdf.surfaceArea(), vs, halfWidth),
                      "the narrow band of " + sdf.describe() + " at voxel size " +
                          std::to_string(vs));

    const double band = halfWidth * vs;
    const float background = float(band);
    auto grid = openvdb::FloatGrid::create(background);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(vs));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);

    const BandPlan plan = planBand(sdf, wb, vs, halfWidth);
    const std::vector<Coord>& node1Band = plan.node1Band;
    const auto& tiles = plan.tiles;
    const uint64_t insideFromTiles = plan.insideFromTiles, evaluations = plan.evaluations;

    // Level 0: leaves, in parallel; each task owns its result slot (deterministic).
    std::vector<Node1Result> results(node1Band.size());
    std::vector<TreeLeafSink> sinks(node1Band.size());
    for (auto& sink : sinks) sink.background = background;
    auto work = [&](const tbb::blocked_range<size_t>& r) {
        for (size_t n = r.begin(); n != r.end(); ++n)
            fillNode1(sdf, node1Band[n], vs, band, background, half, results[n], sinks[n]);
    };
    if (threaded) tbb::parallel_for(tbb::blocked_range<size_t>(0, node1Band.size(), 1), work);
    else work(tbb::blocked_range<size_t>(0, node1Band.size()));

    BandStats st;
    st.insideVoxels = insideFromTiles;
    st.evaluations = evaluations;
    auto& tree = grid->tree();
    for (const auto& t : tiles) tree.addTile(t.first, t.second, -background, false);
    st.tiles = tiles.size();
    double errSum = 0.0;
    for (size_t n = 0; n < results.size(); ++n) {
        Node1Result& res = results[n];
        errSum += res.errSum;
        st.maxErrorVoxels = std::max(st.maxErrorVoxels, res.errMax / vs);
        for (const Coord& c : res.leafTiles) tree.addTile(1, c, -background, false);
        st.tiles += res.leafTiles.size();
        for (auto& leaf : sinks[n].leaves) {
            tree.addLeaf(leaf.release());
            ++st.leafNodes;
        }
        st.activeVoxels += res.active;
        st.insideVoxels += res.inside;
        st.evaluations += res.evaluations;
    }
    st.meanErrorVoxels = st.activeVoxels ? errSum / vs / double(st.activeVoxels) : 0.0;
    if (st.insideVoxels == 0) {
        tree.clear();
        st = BandStats{0, 0, 0, 0, st.evaluations};
    }
    if (stats) *stats = st;
    return grid;
}

} // namespace dmap
