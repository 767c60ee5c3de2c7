#include "core/levelset/error_metrics.h"

#include "core/base/errors.h"

#include <nanovdb/NanoVDB.h>
#include <openvdb/math/Half.h>
#include <openvdb/math/Maps.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace dmap {
namespace {

/// Visits the active voxels of `grid` leaf by leaf in parallel. makeDecode() is
/// called once per task and returns a callable (Coord, float stored) -> double.
template <typename MakeDecode>
ErrorStats measure(const openvdb::FloatGrid& grid, const ExactDistance& exact,
                   MakeDecode makeDecode) {
    using LeafT = openvdb::FloatTree::LeafNodeType;
    openvdb::tree::LeafManager<const openvdb::FloatTree> leaves(grid.tree());
    std::vector<ErrorPartial> parts(leaves.leafCount());
    // Our grids have linear transforms: index -> world is one affine matrix,
    // applied directly instead of through the virtual map per voxel.
    const openvdb::Mat4d m = grid.transform().baseMap()->getAffineMap()->getMat4();
    const double vs = grid.voxelSize()[0];
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.leafCount(), 16),
                      [&](const tbb::blocked_range<size_t>& r) {
                          auto decode = makeDecode();
                          for (size_t i = r.begin(); i != r.end(); ++i) {
                              const LeafT& leaf = leaves.leaf(i);
                              const float* values = leaf.buffer().data();
                              const openvdb::Coord origin = leaf.origin();
                              ErrorPartial p;
                              for (auto it = leaf.getValueMask().beginOn(); it; ++it) {
                                  const openvdb::Index n = it.pos();
                                  const openvdb::Coord ijk = origin + LeafT::offsetToLocalCoord(n);
                                  const double stored = decode(ijk, values[n]);
                                  const Vec3d w = m.transform(Vec3d(ijk.x(), ijk.y(), ijk.z()));
                                  p.add(std::abs(stored - exact(w)) / vs);
                              }
                              parts[i] = p;
                          }
                      });
    return combinePartials(parts);
}

template <typename BuildT>
ErrorStats measureNanoT(const openvdb::FloatGrid& ref, const NanoHandle& h, const ExactDistance& exact) {
    const auto* g = h.grid<BuildT>();
    if (!g) throw UserError("NanoVDB grid does not have the expected value type");
    return measure(ref, exact, [g] {
        return [acc = g->getAccessor()](const openvdb::Coord& c, float) mutable {
            return double(acc.getValue(nanovdb::Coord(c.x(), c.y(), c.z())));
        };
    });
}

} // namespace

ErrorStats combinePartials(const std::vector<ErrorPartial>& parts) {
    ErrorStats s;
    double sum = 0.0;
    for (const ErrorPartial& p : parts) {
        sum += p.sum;
        s.maxAbsVoxels = std::max(s.maxAbsVoxels, p.max);
        s.samples += p.n;
    }
    s.meanAbsVoxels = s.samples ? sum / double(s.samples) : 0.0;
    return s;
}

ErrorStats measureGridError(const openvdb::FloatGrid& grid, Encoding storage, const ExactDistance& exact) {
    if (storage == Encoding::Half) {
        return measure(grid, exact, [] {
            return [](const openvdb::Coord&, float v) { return double(float(openvdb::math::half(v))); };
        });
    }
    return measure(grid, exact, [] { return [](const openvdb::Coord&, float v) { return double(v); }; });
}

ErrorStats measureNanoError(const openvdb::FloatGrid& ref, const NanoHandle& h, const ExactDistance& exact) {
    switch (nanoEncoding(h)) {
    case Encoding::Fp16: return measureNanoT<nanovdb::Fp16>(ref, h, exact);
    case Encoding::Fp8: return measureNanoT<nanovdb::Fp8>(ref, h, exact);
    default: return measureNanoT<float>(ref, h, exact);
    }
}

} // namespace dmap
