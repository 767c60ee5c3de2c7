// error_metrics.h: error of a stored distance grid against an exact distance.
//
// Every active voxel is compared: the value as stored (float, half rounding, or a
// NanoVDB grid's decoded Fp16/Fp8 code) against exact(world position of the voxel
// centre), computed in double. Results are in voxels and deterministic (partial
// sums per leaf, added in leaf order).
#pragma once

#include "core/grid/encoding.h"
#include "core/levelset/nano.h"
#include "core/analytic/shapes.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <functional>
#include <vector>

namespace dmap {

struct ErrorStats {
    double maxAbsVoxels = 0.0;
    double meanAbsVoxels = 0.0;
    uint64_t samples = 0;
};

using ExactDistance = std::function<double(const Vec3d& world)>;

/// One task's running |error| sum, max and count. Parallel measurements keep one
/// per task slot and combine them in slot order, so results are deterministic.
struct ErrorPartial {
    double sum = 0.0, max = 0.0;
    uint64_t n = 0;
    void add(double e) {
        sum += e;
        if (e > max) max = e;
        ++n;
    }
};

/// Max, mean and count over all partials, summed in order (units as added).
ErrorStats combinePartials(const std::vector<ErrorPartial>& parts);

/// Error of `grid`'s active voxels stored with `storage` (Float or Half).
ErrorStats measureGridError(const openvdb::FloatGrid& grid, Encoding storage,
                            const ExactDistance& exact);

/// Error of a NanoVDB grid at the active voxels of `reference` (the grid it was made from).
ErrorStats measureNanoError(const openvdb::FloatGrid& reference, const NanoHandle& nano,
                            const ExactDistance& exact);

} // namespace dmap
