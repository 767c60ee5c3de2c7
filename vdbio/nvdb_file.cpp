#include "vdbio/nvdb_file.h"

#include "vdbio/atomic_file.h"
#include "core/base/errors.h"

#include <nanovdb/util/IO.h>

#include <cctype>
#include <fstream>

namespace dmap {

GridFileKind gridFileKind(const std::filesystem::path& p) {
    std::string ext = p.extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c))); // x.VDB is a .vdb
    if (ext == ".vdb") return GridFileKind::Vdb;
    if (ext == ".nvdb") return GridFileKind::Nvdb;
    throw UserError(p.string() + ": unknown grid file extension \"" + ext + "\"; valid: .vdb, .nvdb");
}

void writeNvdb(const std::filesystem::path& path, const std::vector<NanoHandle>& handles) {
    AtomicFile out(path);
    {
        std::ofstream os(out.tempPath(), std::ios::binary);
        if (!os) throw UserError(path.string() + ": cannot write to the folder");
        try {
            nanovdb::io::writeGrids<nanovdb::HostBuffer, std::vector>(os, handles, nanovdb::io::Codec::NONE);
        } catch (const std::exception& e) { // NanoVDB throws on a failed stream write
            throw UserError(path.string() + ": the write was cut short (disk full or a file-size limit?): " + e.what() +
                            "; nothing was written");
        }
        os.flush();
        if (!os) throw UserError(path.string() + ": the write was cut short (disk full or a file-size limit?); nothing was written");
    }
    out.commit();
}

std::vector<NanoHandle> readNvdb(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
        throw UserError(path.string() + ": no such file");
    try {
        return nanovdb::io::readGrids<nanovdb::HostBuffer, std::vector>(path.string());
    } catch (const std::exception& e) {
        throw UserError(path.string() + ": not a readable NanoVDB file (" + e.what() + ")");
    }
}

} // namespace dmap
