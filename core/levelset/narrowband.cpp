#include "core/levelset/narrowband.h"

#include "core/base/errors.h"

#include <openvdb/math/Half.h>
#include <openvdb/tree/LeafNode.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <vector>

namespace dmap {
namespace {

using LeafT = openvdb::FloatTree::LeafNodeType;
using openvdb::Coord;

constexpr int kLeafDim = int(LeafT::DIM);                               // 8
constexpr int kNode1Dim = int(openvdb::FloatTree::RootNodeType::ChildNodeType::ChildNodeType::DIM); // 128
constexpr int kNode2Dim = int(openvdb::FloatTree::RootNodeType::ChildNodeType::DIM);                // 4096

/// Largest index magnitude we accept; keeps every Coord and block origin far from
/// int32 overflow (OpenVDB's own limit is about 2^31).
constexpr double kMaxIndex = 1.0e9;

enum class BlockClass { Outside, Inside, Band };

/// Classifies an aligned cube of `dim` voxels at `origin` by its centre distance.
/// The farthest voxel centre is sqrt(3)*(dim-1)/2 voxels from the cube centre, and
/// the SDF changes by at most that much over the cube (1-Lipschitz).
template <typename Sdf>
BlockClass classify(const Sdf& sdf, const Coord& origin, int dim, double vs, double band) {
    const double half = 0.5 * (dim - 1);
    const Vec3d c((origin.x() + half) * vs, (origin.y() + half) * vs, (origin.z() + half) * vs);
    const double r = std::sqrt(3.0) * half * vs;
    const double d = sdf.distance(c);
    if (d - r >= band) return BlockClass::Outside;
    if (d + r <= -band) return BlockClass::Inside;
    return BlockClass::Band;
}

struct Node1Result {
    std::vector<std::unique_ptr<LeafT>> leaves;
    std::vector<Coord> leafTiles; // interior 8^3 tiles
    uint64_t active = 0, inside = 0, evaluations = 0;
    double errSum = 0.0, errMax = 0.0; // world units
};

template <typename Sdf>
void fillNode1(const Sdf& sdf, const Coord& origin, double vs, double band, float background,
               bool half, Node1Result& out) {
    const float inside = -background;
    for (int i = 0; i < kNode1Dim; i += kLeafDim)
        for (int j = 0; j < kNode1Dim; j += kLeafDim)
            for (int k = 0; k < kNode1Dim; k += kLeafDim) {
                const Coord lo = origin.offsetBy(i, j, k);
                const BlockClass bc = classify(sdf, lo, kLeafDim, vs, band);
                ++out.evaluations;
                if (bc == BlockClass::Outside) continue;
                if (bc == BlockClass::Inside) {
                    out.leafTiles.push_back(lo);
                    out.inside += LeafT::NUM_VOXELS;
                    continue;
                }
                auto leaf = std::make_unique<LeafT>(lo, background, false);
                uint64_t active = 0, negative = 0;
                float* values = leaf->buffer().data(); // filled with +background
                auto& mask = leaf->getValueMask();
                // Rows of 8 voxels along z: a row whose centre is farther than its
                // half-length (3.5 voxels) beyond the band is filled without
                // evaluating its voxels.
                constexpr double kRowHalf = 0.5 * (kLeafDim - 1);
                for (int x = 0; x < kLeafDim; ++x)
                    for (int y = 0; y < kLeafDim; ++y) {
                        const double wx = (lo.x() + x) * vs, wy = (lo.y() + y) * vs;
                        const double dc = sdf.distance(Vec3d(wx, wy, (lo.z() + kRowHalf) * vs));
                        ++out.evaluations;
                        const openvdb::Index base = LeafT::coordToOffset(lo.offsetBy(x, y, 0));
                        if (dc - kRowHalf * vs >= band) continue; // outside: stays +background
                        if (dc + kRowHalf * vs <= -band) {
                            for (int z = 0; z < kLeafDim; ++z) values[base + z] = inside;
                            negative += kLeafDim;
                            continue;
                        }
                        double d[kLeafDim];
                        sdf.distanceRowZ(wx, wy, lo.z(), vs, kLeafDim, d);
                        out.evaluations += kLeafDim;
                        for (int z = 0; z < kLeafDim; ++z) {
                            if (d[z] < 0) ++negative;
                            if (std::abs(d[z]) < band) {
                                const float v = float(d[z]);
                                values[base + z] = v;
                                mask.setOn(base + z);
                                ++active;
                                const double stored = half ? double(float(openvdb::math::half(v))) : double(v);
                                const double e = std::abs(stored - d[z]);
                                out.errSum += e;
                                out.errMax = std::max(out.errMax, e);
                            } else if (d[z] < 0) {
                                values[base + z] = inside;
                            }
                        }
                    }
                out.inside += negative;
                if (active == 0) {
                    // Corners of the block were in the band's reach but no centre is:
                    // keep sparse, a uniform interior block becomes a tile.
                    if (negative == LeafT::NUM_VOXELS) out.leafTiles.push_back(lo);
                    else if (negative == 0) continue;
                    else out.leaves.push_back(std::move(leaf));
                    continue;
                }
                out.active += active;
                out.leaves.push_back(std::move(leaf));
            }
}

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

    // Index box of every voxel that can be in the band.
    const int pad = int(std::ceil(halfWidth)) + 1;
    Coord lo, hi;
    for (int i = 0; i < 3; ++i) {
        lo[i] = int(std::floor(wb.min()[i] / vs)) - pad;
        hi[i] = int(std::ceil(wb.max()[i] / vs)) + pad;
    }
    auto alignDown = [](int v, int dim) { return int(std::floor(double(v) / dim)) * dim; };

    // Level 2 (4096^3) and level 1 (128^3) classification, serial and cheap.
    std::vector<Coord> node1Band;
    std::vector<std::pair<int, Coord>> tiles; // (tree level, origin) of interior tiles
    uint64_t insideFromTiles = 0, evaluations = 0;
    for (int x = alignDown(lo.x(), kNode2Dim); x <= hi.x(); x += kNode2Dim)
        for (int y = alignDown(lo.y(), kNode2Dim); y <= hi.y(); y += kNode2Dim)
            for (int z = alignDown(lo.z(), kNode2Dim); z <= hi.z(); z += kNode2Dim) {
                const Coord o2(x, y, z);
                const BlockClass c2 = classify(sdf, o2, kNode2Dim, vs, band);
                ++evaluations;
                if (c2 == BlockClass::Outside) continue;
                if (c2 == BlockClass::Inside) {
                    tiles.emplace_back(3, o2);
                    insideFromTiles += uint64_t(kNode2Dim) * kNode2Dim * kNode2Dim;
                    continue;
                }
                // Only the node1 blocks overlapping the padded index box can be in reach.
                for (int i = std::max(x, alignDown(lo.x(), kNode1Dim)); i < x + kNode2Dim && i <= hi.x(); i += kNode1Dim)
                    for (int j = std::max(y, alignDown(lo.y(), kNode1Dim)); j < y + kNode2Dim && j <= hi.y(); j += kNode1Dim)
                        for (int k = std::max(z, alignDown(lo.z(), kNode1Dim)); k < z + kNode2Dim && k <= hi.z(); k += kNode1Dim) {
                            const Coord o1(i, j, k);
                            const BlockClass c1 = classify(sdf, o1, kNode1Dim, vs, band);
                            ++evaluations;
                            if (c1 == BlockClass::Outside) continue;
                            if (c1 == BlockClass::Inside) {
                                tiles.emplace_back(2, o1);
                                insideFromTiles += uint64_t(kNode1Dim) * kNode1Dim * kNode1Dim;
                            } else {
                                node1Band.push_back(o1);
                            }
                        }
            }

    // Level 0: leaves, in parallel; each task owns its result slot (deterministic).
    std::vector<Node1Result> results(node1Band.size());
    auto work = [&](const tbb::blocked_range<size_t>& r) {
        for (size_t n = r.begin(); n != r.end(); ++n)
            fillNode1(sdf, node1Band[n], vs, band, background, half, results[n]);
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
    for (auto& res : results) {
        errSum += res.errSum;
        st.maxErrorVoxels = std::max(st.maxErrorVoxels, res.errMax / vs);
        for (const Coord& c : res.leafTiles) tree.addTile(1, c, -background, false);
        st.tiles += res.leafTiles.size();
        for (auto& leaf : res.leaves) {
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
