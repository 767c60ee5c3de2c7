#include "error_metrics.h"

#include "errors.h"

#include <nanovdb/NanoVDB.h>
#include <openvdb/math/Half.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace dmap {
namespace {

struct Partial {
    double sum = 0.0, max = 0.0;
    uint64_t n = 0;
};

/// Visits the active voxels of `grid` leaf by leaf in parallel. makeDecode() is
/// called once per task and returns a callable (Coord, float stored) -> double.
template <typename MakeDecode>
ErrorStats measure(const openvdb::FloatGrid& grid, const ExactDistance& exact,
                   MakeDecode makeDecode) {
    openvdb::tree::LeafManager<const openvdb::FloatTree> leaves(grid.tree());
    std::vector<Partial> parts(leaves.leafCount());
    const auto& xform = grid.transform();
    const double vs = grid.voxelSize()[0];
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.leafCount(), 16),
                      [&](const tbb::blocked_range<size_t>& r) {
                          auto decode = makeDecode();
                          for (size_t i = r.begin(); i != r.end(); ++i) {
                              Partial p;
                              for (auto it = leaves.leaf(i).cbeginValueOn(); it; ++it) {
                                  const openvdb::Coord ijk = it.getCoord();
                                  const double stored = decode(ijk, *it);
                                  const double e =
                                      std::abs(stored - exact(xform.indexToWorld(ijk))) / vs;
                                  p.sum += e;
                                  p.max = std::max(p.max, e);
                                  ++p.n;
                              }
                              parts[i] = p;
                          }
                      });
    ErrorStats s;
    double sum = 0.0;
    for (const Partial& p : parts) {
        sum += p.sum;
        s.maxAbsVoxels = std::max(s.maxAbsVoxels, p.max);
        s.samples += p.n;
    }
    s.meanAbsVoxels = s.samples ? sum / double(s.samples) : 0.0;
    return s;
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
