#include "vdbio/nvdb_file.h"

#include "vdbio/atomic_file.h"
#include "core/base/errors.h"
#include "core/grid/nano_validate.h"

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

namespace {

/// nanovdb::io's file layout (nanovdb/util/IO.h), read with every size checked
/// against the file: segments of a Header, one MetaData and name per grid, then
/// the grids' bytes.
class NvdbReader {
public:
    explicit NvdbReader(const std::filesystem::path& p) : path_(p), in_(p, std::ios::binary) {
        if (!in_) throw UserError(p.string() + ": cannot open the file");
        std::error_code ec;
        size_ = std::filesystem::file_size(p, ec);
        if (ec) throw UserError(p.string() + ": cannot read the file size");
    }
    uint64_t pos() const { return pos_; }
    uint64_t left() const { return size_ - pos_; }
    [[noreturn]] void damaged(const std::string& what, uint64_t at) const {
        throw UserError(path_.string() + ": damaged NanoVDB file: " + what + ", at byte " + std::to_string(at) + " of " +
                        std::to_string(size_) + "; a .nvdb file as dmap convert or nanovdb_convert writes it was expected");
    }
    void read(void* dst, uint64_t n, const std::string& what) {
        if (n > left()) damaged(what + " needs " + std::to_string(n) + " bytes, the file ends after " + std::to_string(left()), pos_);
        in_.read(static_cast<char*>(dst), std::streamsize(n));
        if (!in_) damaged("read error in " + what, pos_);
        pos_ += n;
    }

private:
    const std::filesystem::path& path_;
    std::ifstream in_;
    uint64_t size_ = 0, pos_ = 0;
};

} // namespace

std::vector<NanoHandle> readNvdb(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
        throw UserError(path.string() + ": no such file" +
                        (std::filesystem::exists(path, ec) ? std::string(" (not a regular file)") : std::string()));
    NvdbReader r(path);
    if (r.left() == 0) throw UserError(path.string() + ": empty file; a NanoVDB file was expected");
    std::vector<NanoHandle> out;
    while (r.left() > 0) {
        const uint64_t segAt = r.pos();
        nanovdb::io::Header h;
        r.read(&h, sizeof h, "a segment header");
        if (h.magic != NANOVDB_MAGIC_NUMBER) {
            if (segAt == 0) throw UserError(path.string() + ": not a NanoVDB file (no NanoVDB magic number)");
            r.damaged("no NanoVDB magic number in segment header", segAt);
        }
        if (h.version.getMajor() != NANOVDB_MAJOR_VERSION_NUMBER)
            r.damaged("NanoVDB file version " + std::to_string(h.version.getMajor()) + "." + std::to_string(h.version.getMinor()) +
                          ", dmap reads " + std::to_string(NANOVDB_MAJOR_VERSION_NUMBER) + ".x",
                      segAt);
        if (h.codec != nanovdb::io::Codec::NONE)
            throw UserError(path.string() + ": compressed NanoVDB grids (codec " + std::to_string(unsigned(h.codec)) +
                            ") are not read by dmap; write the file uncompressed (dmap convert does)");
        if (h.gridCount == 0) r.damaged("a segment of no grids", segAt);
        std::vector<nanovdb::io::MetaData> metas(h.gridCount);
        for (auto& m : metas) {
            const uint64_t at = r.pos();
            r.read(&m, sizeof m, "a grid description");
            if (m.nameSize > r.left()) r.damaged("grid name of " + std::to_string(m.nameSize) + " bytes", at);
            std::string name(m.nameSize, '\0');
            r.read(name.data(), m.nameSize, "a grid name");
            if (m.fileSize != m.gridSize)
                r.damaged("uncompressed grid of " + std::to_string(m.gridSize) + " bytes stored in " + std::to_string(m.fileSize), at);
            if (m.gridSize % 32 != 0 || m.gridSize == 0)
                r.damaged("grid size " + std::to_string(m.gridSize) + " is not a positive multiple of 32", at);
        }
        for (const auto& m : metas) {
            const uint64_t at = r.pos();
            if (m.gridSize > r.left())
                r.damaged("a grid of " + std::to_string(m.gridSize) + " bytes, the file ends after " + std::to_string(r.left()), at);
            checkMemoryBudget(double(m.gridSize), path.string() + ": NanoVDB grid of " + formatBytes(double(m.gridSize)),
                              "read a smaller grid or raise DMAP_MEMORY_LIMIT_MB");
            auto buffer = nanovdb::HostBuffer::create(m.gridSize);
            r.read(buffer.data(), m.gridSize, "a grid");
            validateNanoGrid(buffer.data(), m.gridSize, NanoSource{path.string(), out.size(), at});
            NanoHandle h(std::move(buffer));
            if (const std::string bad = describeNonFinite(h); !bad.empty())
                throw UserError(nonFiniteMessage(path.string(), h.gridMetaData()->shortGridName(), bad));
            out.push_back(std::move(h));
        }
    }
    return out;
}

} // namespace dmap
