// dmap_fuzz_seeds OUTDIR: the seed files that need dmap's writers: a cube as
// OM, binary PLY and binary STL (writeMeshFile), a 4x4 EXR (writeExr), and small
// NanoVDB grids (writeNvdb) of each encoding: an empty tree, and root tiles only,
// each with and without a checksum. fuzz/make_seeds.sh writes the text formats.
#include "core/grid/nano_handle.h"
#include "vdbio/exr_io.h"
#include "vdbio/mesh_io.h"
#include "vdbio/nvdb_file.h"

#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/GridChecksum.h>

#include <cstring>
#include <iostream>

namespace {

dmap::TriangleMesh cube() {
    dmap::TriangleMesh m;
    for (int c = 0; c < 8; ++c) m.points.emplace_back(c & 1, (c >> 1) & 1, (c >> 2) & 1);
    const unsigned f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                               {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
    for (const auto& t : f) m.triangles.emplace_back(t[0], t[1], t[2]);
    return m;
}

/// A grid of root tiles only (NanoVDB 32.4's layout: grid, tree, root, tiles).
template <class BuildT> std::vector<dmap::NanoHandle> tiles(int count, bool checksum, nanovdb::GridType type) {
    using RootT = nanovdb::NanoRoot<BuildT>;
    using Tile = typename RootT::DataType::Tile;
    const uint64_t bytes = sizeof(nanovdb::GridData) + sizeof(nanovdb::TreeData<3>) + RootT::memUsage(uint32_t(count));
    auto buffer = nanovdb::HostBuffer::create(bytes);
    std::memset(buffer.data(), 0, bytes);
    auto* gd = reinterpret_cast<nanovdb::GridData*>(buffer.data());
    gd->mMagic = NANOVDB_MAGIC_NUMBER;
    gd->mChecksum = ~uint64_t(0);
    gd->mVersion = nanovdb::Version();
    gd->mFlags = uint32_t(nanovdb::GridFlags::IsBreadthFirst);
    gd->mGridCount = 1;
    gd->mGridSize = bytes;
    std::strcpy(gd->mGridName, "seed");
    gd->mMap.set(0.5, nanovdb::Vec3d(1, 2, 3), 1.0);
    gd->mVoxelSize = nanovdb::Vec3R(0.5);
    gd->mGridClass = nanovdb::GridClass::LevelSet;
    gd->mGridType = type;
    auto* td = reinterpret_cast<nanovdb::TreeData<3>*>(gd + 1);
    td->mNodeOffset[3] = sizeof(nanovdb::TreeData<3>);
    auto* rd = reinterpret_cast<typename RootT::DataType*>(td + 1);
    rd->mBackground = 3.0f;
    rd->mBBox = nanovdb::CoordBBox(nanovdb::Coord(0), nanovdb::Coord(4096 * count - 1, 4095, 4095));
    rd->mTableSize = uint32_t(count);
    for (int t = 0; t < count; ++t) {
        Tile* tile = reinterpret_cast<Tile*>(rd + 1) + t;
        tile->setValue(nanovdb::Coord(4096 * t, 0, 0), t % 2 == 0, t % 2 ? 3.0f : -3.0f);
    }
    dmap::NanoHandle h(std::move(buffer));
    if (checksum) nanovdb::updateChecksum(*h.grid<BuildT>(), nanovdb::ChecksumMode::Partial);
    std::vector<dmap::NanoHandle> v;
    v.push_back(std::move(h));
    return v;
}

} // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::cerr << "usage: dmap_fuzz_seeds OUTDIR\n";
        return 2;
    }
    const std::filesystem::path out = argv[1];
    try {
        std::filesystem::create_directories(out / "om");
        std::filesystem::create_directories(out / "ply");
        std::filesystem::create_directories(out / "stl");
        std::filesystem::create_directories(out / "exr");
        std::filesystem::create_directories(out / "nvdb");
        dmap::writeMeshFile(out / "om" / "cube.om", cube(), true);
        dmap::writeMeshFile(out / "ply" / "cube_binary.ply", cube(), true);
        dmap::writeMeshFile(out / "stl" / "cube_binary.stl", cube(), true);
        std::vector<float> px(16);
        for (int i = 0; i < 16; ++i) px[size_t(i)] = 0.0625f * float(i);
        for (const auto c : {dmap::ExrCompression::None, dmap::ExrCompression::Zip, dmap::ExrCompression::Rle}) {
            dmap::ExrImage im;
            im.width = im.height = 4;
            im.channels = {{"R", px.data(), 1, true}, {"Z", px.data(), 1, false}};
            im.strings["dmap:version"] = "seed";
            im.floats["dmap:seconds"] = 1.5f;
            im.ints["dmap:samples"] = 1;
            im.compression = c;
            dmap::writeExr(out / "exr" / ("image" + std::to_string(int(c)) + ".exr"), im, 1);
        }
        for (const bool cs : {false, true}) {
            const std::string tag = cs ? "_checksum" : "";
            for (int count : {0, 3}) {
                const std::string n = std::to_string(count);
                dmap::writeNvdb(out / "nvdb" / ("float_tiles" + n + tag + ".nvdb"),
                                tiles<float>(count, cs, nanovdb::GridType::Float));
                dmap::writeNvdb(out / "nvdb" / ("fp16_tiles" + n + tag + ".nvdb"),
                                tiles<nanovdb::Fp16>(count, cs, nanovdb::GridType::Fp16));
                dmap::writeNvdb(out / "nvdb" / ("fp8_tiles" + n + tag + ".nvdb"),
                                tiles<nanovdb::Fp8>(count, cs, nanovdb::GridType::Fp8));
            }
        }
    } catch (const std::exception& e) {
        std::cerr << "dmap_fuzz_seeds: " << e.what() << "\n";
        return 1;
    }
    return 0;
}
