// band_fill.h (internal to core/levelset): the block classification and leaf
// filling that sampleNarrowBand (narrowband.cpp) and sampleNarrowBandNano
// (nano_band.cpp) share. Not a public header: it instantiates per SDF type.
#pragma once

#include "core/analytic/shapes.h"

#include <openvdb/math/Half.h>
#include <openvdb/openvdb.h>
#include <openvdb/tree/LeafNode.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

namespace dmap::band {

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

/// One 128^3 block's sampling, apart from its leaves (which go to the sink).
struct Node1Result {
    std::vector<Coord> leafTiles; // interior 8^3 tiles
    uint64_t active = 0, inside = 0, evaluations = 0, leaves = 0;
    double errSum = 0.0, errMax = 0.0; // world units (errors of float or half storage)
};

/// Samples the 8^3 blocks of the 128^3 block at `origin` in child order (x, then y,
/// then z: the order of a tree's child offsets). Each leaf is filled in the leaf
/// sink.begin(lo) returns (all +background and inactive on entry), then
/// sink.end(leaf, kept) tells whether it stays: the caller owns what is kept.
template <typename Sdf, typename Sink>
void fillNode1(const Sdf& sdf, const Coord& origin, double vs, double band, float background,
               bool half, Node1Result& out, Sink& sink) {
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
                LeafT* leaf = sink.begin(lo);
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
                    const bool keep = negative != LeafT::NUM_VOXELS && negative != 0;
                    if (negative == LeafT::NUM_VOXELS) out.leafTiles.push_back(lo);
                    out.leaves += keep;
                    sink.end(*leaf, keep);
                    continue;
                }
                out.active += active;
                ++out.leaves;
                sink.end(*leaf, true);
            }
}


/// The blocks above the leaves: interior tiles (tree level, origin) and the 128^3
/// blocks the band reaches, in the order of the level-2 then level-1 scan.
struct BandPlan {
    std::vector<Coord> node1Band;
    std::vector<std::pair<int, Coord>> tiles; ///< (tree level, origin) of interior tiles
    uint64_t insideFromTiles = 0, evaluations = 0;
};

/// Level 2 (4096^3) and level 1 (128^3) classification, serial and cheap.
template <typename Sdf>
BandPlan planBand(const Sdf& sdf, const BBoxd& wb, double vs, double halfWidth) {
    const double band = halfWidth * vs;
    BandPlan p;
    std::vector<Coord>& node1Band = p.node1Band;
    auto& tiles = p.tiles;
    uint64_t& insideFromTiles = p.insideFromTiles;
    uint64_t& evaluations = p.evaluations;
    // Index box of every voxel that can be in the band.
    const int pad = int(std::ceil(halfWidth)) + 1;
    Coord lo, hi;
    for (int i = 0; i < 3; ++i) {
        lo[i] = int(std::floor(wb.min()[i] / vs)) - pad;
        hi[i] = int(std::ceil(wb.max()[i] / vs)) + pad;
    }
    auto alignDown = [](int v, int dim) { return int(std::floor(double(v) / dim)) * dim; };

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

    return p;
}

} // namespace dmap::band
