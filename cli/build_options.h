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
};

} // namespace dmap
