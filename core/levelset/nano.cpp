// The only translation unit that instantiates NanoVDB's OpenToNanoVDB (heavy templates).
#include "core/levelset/nano.h"

#include "core/base/errors.h"

#include <nanovdb/util/NanoToOpenVDB.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <cmath>
#include <sstream>

namespace dmap {

NanoHandle toNano(const openvdb::FloatGrid& grid, Encoding e, NanoUse use) {
    using Buf = nanovdb::HostBuffer;
    // In memory for the renderer: bounding boxes only (the marcher builds its own
    // sign masks), no checksum. Files keep every statistic and the checksum.
    const bool file = use == NanoUse::File;
    const auto stats = file ? nanovdb::StatsMode::Default : nanovdb::StatsMode::BBox;
    const auto checksum = file ? nanovdb::ChecksumMode::Default : nanovdb::ChecksumMode::Disable;
    switch (e) {
    case Encoding::Float:
        return nanovdb::openToNanoVDB<Buf, openvdb::FloatTree, float>(grid, stats, checksum);
    case Encoding::Fp16:
        return nanovdb::openToNanoVDB<Buf, openvdb::FloatTree, nanovdb::Fp16>(grid, stats, checksum);
    case Encoding::Fp8:
        return nanovdb::openToNanoVDB<Buf, openvdb::FloatTree, nanovdb::Fp8>(grid, stats, checksum);
    case Encoding::Half: break;
    }
    throw UserError("encoding half exists only in .vdb files; for .nvdb use float, fp16 or fp8");
}

openvdb::FloatGrid::Ptr fromNano(const NanoHandle& handle) {
    const auto* m = handle.gridMetaData();
    if (!m) return nullptr;
    const nanovdb::GridType t = m->gridType();
    if (t != nanovdb::GridType::Float && t != nanovdb::GridType::Fp16 && t != nanovdb::GridType::Fp8) return nullptr;
    return openvdb::gridPtrCast<openvdb::FloatGrid>(nanovdb::nanoToOpenVDB(handle));
}

std::string describeNonFinite(const openvdb::FloatGrid& grid) {
    auto text = [](const char* what, float v, const openvdb::Coord& c) {
        std::ostringstream s;
        s << what << " " << v << " at voxel (" << c.x() << ", " << c.y() << ", " << c.z() << ")";
        return s.str();
    };
    if (!std::isfinite(grid.background())) return text("background", grid.background(), openvdb::Coord(0));
    for (auto it = grid.tree().cbeginValueAll(); it; ++it) // tiles and voxels, active or not
        if (!std::isfinite(*it)) return text(it.isVoxelValue() ? "value" : "tile value", *it, it.getCoord());
    return {};
}

} // namespace dmap
