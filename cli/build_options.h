// build_options.h: command-line overrides for building scene objects (build.h),
// apart from the builder so code that only passes them on (cli/commands.h) does
// not include OpenVDB's headers.
#pragma once

#include "core/grid/encoding.h"

#include <optional>

namespace dmap {

struct BuildOptions {
    std::optional<double> voxelSize;  ///< world units
    std::optional<int> resolution;    ///< voxels along the longest bounding-box side
    std::optional<double> halfWidth;  ///< voxels
    std::optional<Encoding> encoding;
    bool threaded = true;
    /// The grids go to a .nvdb file: analytic sources are sampled straight into
    /// NanoVDB (core/levelset/nano_band.h), without an OpenVDB float grid.
    bool nanoOutput = false;
};

} // namespace dmap
