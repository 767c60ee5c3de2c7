#include "vdbio/vdb_file.h"

#include "vdbio/atomic_file.h"
#include "vdbio/vdb_direct.h"
#include "core/base/errors.h"

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>

#include <fstream>
#include <mutex>

namespace dmap {

void initVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

void stampMetadata(openvdb::GridBase& g, const std::string& source, double hw, double maxErr, const std::string& reference) {
    g.insertMeta("dmap:version", openvdb::StringMetadata(DMAP_VERSION));
    g.insertMeta("dmap:source", openvdb::StringMetadata(source));
    g.insertMeta("dmap:half_width", openvdb::DoubleMetadata(hw));
    if (maxErr >= 0) g.insertMeta("dmap:max_error", openvdb::DoubleMetadata(maxErr));
    if (!reference.empty()) g.insertMeta(kReferenceMeta, openvdb::StringMetadata(reference));
    else g.removeMeta(kReferenceMeta);
}

std::string referenceMetadata(const openvdb::GridBase& g) {
    const auto m = g.getMetadata<openvdb::StringMetadata>(kReferenceMeta);
    return m ? m->value() : std::string();
}

void writeVdb(const std::filesystem::path& path, const openvdb::GridPtrVec& grids) {
    initVdb();
    AtomicFile out(path);
    try {
        openvdb::io::File file(out.tempPath().string());
        // Active-mask compression only: inactive values are dropped (they are
        // +-background); active floats barely compress, so Blosc/zip would cost write
        // time for little (docs/performance-log.md). Every VDB reader takes this mode.
        file.setCompression(openvdb::io::COMPRESS_ACTIVE_MASK);
        file.write(grids);
        file.close();
    } catch (const openvdb::Exception& e) {
        throw UserError(path.string() + ": cannot write: " + e.what());
    }
    if (!vdbFileComplete(out.tempPath()))
        throw UserError(path.string() + ": the write was cut short (disk full or a file-size limit?); nothing was written");
    out.commit();
}

openvdb::GridPtrVec readVdb(const std::filesystem::path& path) {
    initVdb();
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
        throw UserError(path.string() + ": no such file");
    checkVdbStructure(path); // before OpenVDB, which follows the file's counts and sizes as they are
    std::ifstream in(path, std::ios::binary);
    if (!in) throw UserError(path.string() + ": cannot open the file");
    openvdb::GridPtrVecPtr grids;
    try {
        // io::Stream over our own stream, so a short read (a truncated file, which
        // io::File can return as a silently incomplete grid) is detected below.
        openvdb::io::Stream stream(in, /*delayLoad=*/false);
        grids = stream.getGrids();
    } catch (const std::exception& e) {
        throw UserError(path.string() + ": not a readable OpenVDB file (" + e.what() + ")");
    }
    if (in.fail())
        throw UserError(path.string() + ": the file ends early (truncated or damaged); it holds " +
                        std::to_string(std::filesystem::file_size(path, ec)) + " bytes");
    return grids ? *grids : openvdb::GridPtrVec{};
}

} // namespace dmap
