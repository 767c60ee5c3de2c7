#include "vdbio/nvdb_file.h"

#include "vdbio/atomic_file.h"
#include "core/base/errors.h"
#include "core/grid/nano_validate.h"

#include <nanovdb/util/IO.h>

#include <blosc.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <fstream>
#include <memory>

namespace dmap {

GridFileKind gridFileKind(const std::filesystem::path& p) {
    std::string ext = p.extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c))); // x.VDB is a .vdb
    if (ext == ".vdb") return GridFileKind::Vdb;
    if (ext == ".nvdb") return GridFileKind::Nvdb;
    throw UserError(p.string() + ": unknown grid file extension \"" + ext + "\"; valid: .vdb, .nvdb");
}

const char* toString(NvdbCodec c) {
    switch (c) {
    case NvdbCodec::Zip: return "zip";
    case NvdbCodec::Blosc: return "blosc";
    default: return "none";
    }
}

NvdbCodec parseNvdbCodec(const std::string& s) {
    if (s == "none") return NvdbCodec::None;
    if (s == "zip") return NvdbCodec::Zip;
    if (s == "blosc") return NvdbCodec::Blosc;
    throw UserError("--codec \"" + s + "\" is unknown; valid: none, zip, blosc (NanoVDB's file codecs, .nvdb only)");
}

namespace {

using Bytes = std::vector<unsigned char>;
constexpr uint64_t kBloscChunk = nanovdb::io::Internal::MAX_SIZE; // NanoVDB's reader splits at the same size
constexpr size_t kZipBlock = size_t(4) << 20;            // deflated in parallel, one stream
// zstd at level 3 inside Blosc: on the R=1000 fp8 sphere 1.02 bytes per voxel in 1.5 s of
// write stage, against 0.94 in 2.6 s at level 5 and 1.70 with lz4 (docs/performance.md).
constexpr int kBloscLevel = 3;
constexpr const char* kBloscCompressor = "zstd";

/// A zlib stream of n bytes whose deflate blocks are compressed in parallel (as
/// pigz does): each 4 MB piece is raw deflate ending on a byte boundary (a sync
/// flush, the last one finished), the pieces concatenated after the zlib header,
/// then the Adler-32 of the whole. zlib's uncompress reads it as any zlib stream.
/// Returned as its parts (header, pieces, trailer), written one after the other.
std::vector<Bytes> zipStream(const unsigned char* data, uint64_t n, const std::string& what) {
    const size_t pieces = std::max<size_t>(1, size_t((n + kZipBlock - 1) / kZipBlock));
    std::vector<Bytes> out(pieces);
    std::vector<uLong> adler(pieces);
    tbb::parallel_for(size_t(0), pieces, [&](size_t i) {
        const uint64_t at = uint64_t(i) * kZipBlock, len = std::min<uint64_t>(kZipBlock, n - std::min(n, at));
        z_stream z{};
        if (deflateInit2(&z, 6, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY) != Z_OK) throw std::bad_alloc();
        Bytes& o = out[i];
        o.resize(deflateBound(&z, uLong(len)) + 16);
        z.next_in = const_cast<Bytef*>(data + at);
        z.avail_in = uInt(len);
        z.next_out = o.data();
        z.avail_out = uInt(o.size());
        const int rc = deflate(&z, i + 1 == pieces ? Z_FINISH : Z_SYNC_FLUSH);
        const bool ok = i + 1 == pieces ? rc == Z_STREAM_END : rc == Z_OK && z.avail_in == 0 && z.avail_out > 0;
        o.resize(o.size() - z.avail_out);
        deflateEnd(&z);
        if (!ok) throw UserError(what + ": zlib compression failed (deflate " + std::to_string(rc) + "); nothing was written");
        adler[i] = adler32(1L, data + at, uInt(len));
    });
    uLong a = adler[0];
    for (size_t i = 1; i < pieces; ++i) a = adler32_combine(a, adler[i], z_off_t(std::min<uint64_t>(kZipBlock, n - uint64_t(i) * kZipBlock)));
    Bytes trailer;
    for (int k = 3; k >= 0; --k) trailer.push_back(static_cast<unsigned char>(a >> (8 * k)));
    out.insert(out.begin(), Bytes{0x78, 0x9c}); // zlib header: deflate, 32 KB window, default level
    out.push_back(std::move(trailer));
    return out;
}

/// Writes one grid's bytes as NanoVDB's Internal::write lays them out for the
/// codec; returns the bytes written. Only one chunk's output is held at a time.
uint64_t writePayload(std::ostream& os, const NanoHandle& h, NvdbCodec codec, const std::string& what) {
    const auto* data = static_cast<const unsigned char*>(h.data());
    const uint64_t n = h.size();
    uint64_t total = 0;
    auto put = [&](const void* b, uint64_t len) {
        os.write(static_cast<const char*>(b), std::streamsize(len));
        total += len;
    };
    if (codec == NvdbCodec::Zip) {
        const std::vector<Bytes> parts = zipStream(data, n, what);
        uint64_t size = 0;
        for (const Bytes& b : parts) size += b.size();
        put(&size, sizeof size);
        for (const Bytes& b : parts) put(b.data(), b.size());
        return total;
    }
    // Blosc: per chunk of up to 1 GB, its compressed size and the Blosc frame, on the
    // threads TBB may use (--threads, a Slurm task's CPUs). Byte shuffle by 2 for fp16
    // codes (R=1000: 2.30 bytes per voxel against 2.33 unshuffled); none for floats,
    // where a 4-byte shuffle measured worse (3.93 against 3.52) or fp8 (1-byte codes).
    const int threads = std::max(1, int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism)));
    const size_t typesize = nanoEncoding(h) == Encoding::Fp16 ? 2 : 1;
    for (uint64_t at = 0; at < n; at += kBloscChunk) {
        const uint64_t len = std::min(kBloscChunk, n - at);
        // Not zero-filled: a chunk's worst case is as large as the grid, and zeroing
        // it would touch every page; blosc touches only what it writes.
        const size_t cap = size_t(len) + BLOSC_MAX_OVERHEAD;
        const std::unique_ptr<unsigned char[]> c(new unsigned char[cap]);
        const int got = blosc_compress_ctx(kBloscLevel, BLOSC_SHUFFLE, typesize, size_t(len), data + at, c.get(), cap,
                                           kBloscCompressor, 0, threads);
        if (got <= 0)
            throw UserError(what + ": blosc compression failed (" + std::to_string(got) +
                            "; a Blosc without zstd?); nothing was written; --codec zip or none");
        const uint64_t size = uint64_t(got);
        put(&size, sizeof size);
        put(c.get(), size);
    }
    return total;
}

} // namespace

uint64_t writeNvdb(const std::filesystem::path& path, const std::vector<NanoHandle>& handles, NvdbCodec codec) {
    AtomicFile out(path);
    uint64_t bytes = 0;
    {
        std::ofstream os(out.tempPath(), std::ios::binary);
        if (!os) throw UserError(path.string() + ": cannot write to the folder");
        try {
            if (codec == NvdbCodec::None) {
                nanovdb::io::writeGrids<nanovdb::HostBuffer, std::vector>(os, handles, nanovdb::io::Codec::NONE);
            } else {
                // NanoVDB's own writer is not used: its zlib call runs on one core, and
                // it ignores a failed compression; the layout is the same.
                // The segment's header first with the stored sizes unknown, the grids
                // streamed after it, then the header again with their sizes.
                nanovdb::io::Segment seg(codec == NvdbCodec::Zip ? nanovdb::io::Codec::ZIP : nanovdb::io::Codec::BLOSC);
                for (const auto& h : handles) seg.add(h);
                const std::streampos head = os.tellp();
                seg.write(os);
                for (size_t i = 0; i < handles.size(); ++i) seg.meta[i].fileSize = writePayload(os, handles[i], codec, path.string());
                const std::streampos end = os.tellp();
                os.seekp(head);
                seg.write(os);
                os.seekp(end);
            }
        } catch (const UserError&) {
            throw; // a compression failure, already said
        } catch (const std::ios_base::failure& e) {
            throw UserError(path.string() + ": the write was cut short (disk full or a file-size limit?): " + e.what() +
                            "; nothing was written");
        } catch (const std::runtime_error& e) { // NanoVDB throws on a failed stream write
            throw UserError(path.string() + ": the write was cut short (disk full or a file-size limit?): " + e.what() +
                            "; nothing was written");
        }
        os.flush();
        if (!os) throw UserError(path.string() + ": the write was cut short (disk full or a file-size limit?); nothing was written");
        bytes = uint64_t(os.tellp());
    }
    out.commit();
    return bytes;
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

/// A ZIP or BLOSC grid payload (NanoVDB's Internal::read layout), every size
/// checked against the grid description before anything is decompressed.
void readCompressed(NvdbReader& r, nanovdb::io::Codec codec, const nanovdb::io::MetaData& m, unsigned char* dst) {
    const uint64_t start = r.pos();
    Bytes tmp;
    auto chunkSize = [&](const char* what) {
        const uint64_t at = r.pos();
        uint64_t size = 0;
        r.read(&size, sizeof size, what);
        const uint64_t used = r.pos() - start;
        if (size > m.fileSize - std::min(m.fileSize, used))
            r.damaged(std::string(what) + " of " + std::to_string(size) + " bytes in a grid stored in " + std::to_string(m.fileSize), at);
        tmp.resize(size_t(size));
        r.read(tmp.data(), size, what);
        return at;
    };
    if (codec == nanovdb::io::Codec::ZIP) {
        const uint64_t at = chunkSize("a zip stream");
        uLongf got = uLongf(m.gridSize);
        const int rc = uncompress(dst, &got, tmp.data(), uLong(tmp.size()));
        if (rc != Z_OK || got != m.gridSize)
            r.damaged("the zip stream does not inflate to the grid's " + std::to_string(m.gridSize) + " bytes (zlib " +
                          std::to_string(rc) + ")",
                      at);
    } else {
        for (uint64_t done = 0; done < m.gridSize;) {
            const uint64_t chunk = std::min(kBloscChunk, m.gridSize - done);
            const uint64_t at = chunkSize("a blosc chunk");
            size_t nbytes = 0;
            if (tmp.size() < BLOSC_MIN_HEADER_LENGTH || blosc_cbuffer_validate(tmp.data(), tmp.size(), &nbytes) != 0 || nbytes != chunk)
                r.damaged("a blosc chunk that is not " + std::to_string(chunk) + " bytes of the grid", at);
            const int got = blosc_decompress_ctx(tmp.data(), dst + done, size_t(chunk), 1);
            if (got < 0 || uint64_t(got) != chunk) r.damaged("a blosc chunk that does not decompress", at);
            done += chunk;
        }
    }
    if (r.pos() - start != m.fileSize)
        r.damaged("a compressed grid of " + std::to_string(r.pos() - start) + " bytes, described as " + std::to_string(m.fileSize), start);
}

} // namespace

std::vector<NanoHandle> readNvdb(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
        throw UserError(path.string() + ": no such file" +
                        (std::filesystem::exists(path, ec) ? std::string(" (not a regular file)") : std::string()));
    NvdbReader r(path);
    if (r.left() == 0) throw UserError(path.string() + ": empty file; a NanoVDB file was expected");
    std::vector<NanoHandle> out;
    double held = 0.0; // bytes of the grids read so far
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
        if (h.codec != nanovdb::io::Codec::NONE && h.codec != nanovdb::io::Codec::ZIP && h.codec != nanovdb::io::Codec::BLOSC)
            r.damaged("codec " + std::to_string(unsigned(h.codec)) + " (valid: 0 none, 1 zip, 2 blosc)", segAt);
        if (h.gridCount == 0) r.damaged("a segment of no grids", segAt);
        if (uint64_t(h.gridCount) * sizeof(nanovdb::io::MetaData) > r.left())
            r.damaged(std::to_string(h.gridCount) + " grid descriptions, the file ends after " + std::to_string(r.left()) + " bytes", segAt);
        std::vector<nanovdb::io::MetaData> metas(h.gridCount);
        for (auto& m : metas) {
            const uint64_t at = r.pos();
            r.read(&m, sizeof m, "a grid description");
            if (m.nameSize > r.left()) r.damaged("grid name of " + std::to_string(m.nameSize) + " bytes", at);
            std::string name(m.nameSize, '\0');
            r.read(name.data(), m.nameSize, "a grid name");
            if (h.codec == nanovdb::io::Codec::NONE && m.fileSize != m.gridSize)
                r.damaged("uncompressed grid of " + std::to_string(m.gridSize) + " bytes stored in " + std::to_string(m.fileSize), at);
            if (m.gridSize % 32 != 0 || m.gridSize == 0)
                r.damaged("grid size " + std::to_string(m.gridSize) + " is not a positive multiple of 32", at);
        }
        for (const auto& m : metas) {
            const uint64_t at = r.pos();
            if (m.fileSize > r.left())
                r.damaged("a grid of " + std::to_string(m.fileSize) + " bytes, the file ends after " + std::to_string(r.left()), at);
            // The grids already read stay in memory: a compressed file can claim far
            // more than its size, so the budget covers them all.
            const double need = held + double(m.gridSize) + (h.codec == nanovdb::io::Codec::NONE ? 0.0 : double(m.fileSize));
            checkMemoryBudget(need, path.string() + ": NanoVDB grids of " + formatBytes(held + double(m.gridSize)),
                              "read a smaller grid or raise DMAP_MEMORY_LIMIT_MB");
            held += double(m.gridSize);
            auto buffer = nanovdb::HostBuffer::create(m.gridSize);
            if (h.codec == nanovdb::io::Codec::NONE) r.read(buffer.data(), m.gridSize, "a grid");
            else readCompressed(r, h.codec, m, static_cast<unsigned char*>(buffer.data()));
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
