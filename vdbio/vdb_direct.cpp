// vdb_direct.cpp: see vdb_direct.h. The format details mirror OpenVDB 10's
// io/Archive (header, descriptors, per-grid compression), io/Compression.h
// (readCompressedValues: per-node metadata byte, inactive values, selection
// mask, zip/blosc chunks with a signed size prefix), tree/RootNode.h,
// InternalNode.h, LeafNode.h (readTopology/readBuffers) and math/Maps.h.
#include "vdbio/vdb_direct.h"

#include "core/base/errors.h"
#include "core/base/huge_pages.h"
#include "core/grid/lazy_leaves.h"
#include "core/grid/nano_validate.h"
#include "core/grid/nanovdb_layout.h"

#include <blosc.h>
#include <nanovdb/NanoVDB.h>
#include <openvdb/math/Coord.h>
#include <openvdb/math/Mat3.h>
#include <openvdb/math/Mat4.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <zlib.h>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

namespace dmap {
namespace {

// Format constants of OpenVDB 10 (openvdb/version.h, io/Compression.h).
constexpr int64_t kVdbMagic = 0x56444220;        // OPENVDB_MAGIC "VDB "
constexpr uint32_t kFileVersion = 224;           // OPENVDB_FILE_VERSION (MULTIPASS_IO)
constexpr uint32_t kZip = 0x1, kActiveMask = 0x2, kBlosc = 0x4; // io::COMPRESS_*
constexpr int kUuidChars = 36;                   // ASCII UUID: 32 hex digits, 4 hyphens
const std::string kHalfSuffix = "_HalfFloat";    // io::HALF_FLOAT_TYPENAME_SUFFIX
const std::string kFloatTree = "Tree_float_5_4_3";
// Per-node metadata byte of active-mask compression (io::NodeMetadata).
enum : int8_t {
    NO_MASK_OR_INACTIVE_VALS, NO_MASK_AND_MINUS_BG, NO_MASK_AND_ONE_INACTIVE_VAL,
    MASK_AND_NO_INACTIVE_VALS, MASK_AND_ONE_INACTIVE_VAL, MASK_AND_TWO_INACTIVE_VALS,
    NO_MASK_AND_ALL_VALS
};

using NGrid = nanovdb::NanoGrid<float>;
using NTree = nanovdb::NanoTree<float>;
using NRoot = nanovdb::NanoRoot<float>;
using NUpper = nanovdb::NanoUpper<float>;
using NLower = nanovdb::NanoLower<float>;
using NLeaf = nanovdb::NanoLeaf<float>;

/// How far ahead of the serial leaf scan the file is prefetched: a few leaf records
/// (the fastest of the distances measured, 2 to 32 KiB).
constexpr size_t kScanPrefetchBytes = 4096;

/// Thrown inside the parser for layouts this reader does not handle: the caller
/// returns std::nullopt.
struct Unsupported {};

/// Read-only mapping of a whole file.
class MappedFile {
public:
    /// populate: map every page at once (the readers decode all of them); false for
    /// a look at a few descriptors.
    explicit MappedFile(const std::filesystem::path& p, bool populate = true) {
        std::error_code ec;
        if (!std::filesystem::is_regular_file(p, ec)) throw UserError(p.string() + ": no such file");
        fd_ = ::open(p.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd_ < 0) throw UserError(p.string() + ": cannot open the file");
        struct stat st {};
        if (::fstat(fd_, &st) != 0) { ::close(fd_); throw UserError(p.string() + ": cannot read the file size"); }
        size_ = size_t(st.st_size);
        if (size_ > 0) {
            void* m = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | (populate ? MAP_POPULATE : 0), fd_, 0);
            if (m == MAP_FAILED) { ::close(fd_); throw UserError(p.string() + ": cannot map the file"); }
            data_ = static_cast<const uint8_t*>(m);
        }
    }
    ~MappedFile() {
        if (data_) ::munmap(const_cast<uint8_t*>(data_), size_);
        if (fd_ >= 0) ::close(fd_);
    }
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;
    const uint8_t* data() const { return data_; }
    size_t size() const { return size_; }

private:
    int fd_ = -1;
    const uint8_t* data_ = nullptr;
    size_t size_ = 0;
};

/// Bounded cursor over the mapped file: every read checks the end first.
class Cursor {
public:
    Cursor(const MappedFile& f, const std::filesystem::path& p) : base_(f.data()), size_(f.size()), path_(p) {}
    Cursor(const Cursor& other, size_t pos) : base_(other.base_), size_(other.size_), pos_(pos), path_(other.path_) {}
    size_t pos() const { return pos_; }
    const uint8_t* base() const { return base_; }
    size_t size() const { return size_; }
    void seek(size_t p) {
        if (p > size_) truncated(p - pos_);
        pos_ = p;
    }
    const uint8_t* take(size_t n) {
        if (n > size_ - pos_) truncated(n);
        const uint8_t* p = base_ + pos_;
        pos_ += n;
        return p;
    }
    template <class T> T get() {
        T v;
        std::memcpy(&v, take(sizeof(T)), sizeof(T));
        return v;
    }
    std::string str() {
        const uint32_t n = get<uint32_t>();
        const auto* p = take(n);
        return std::string(reinterpret_cast<const char*>(p), n);
    }
    [[noreturn]] void truncated(size_t wanted) const {
        throw UserError(path_.string() + ": the file ends early (truncated or damaged): " + std::to_string(wanted) +
                        " more bytes needed at byte " + std::to_string(pos_) + " of " + std::to_string(size_) +
                        "; a complete OpenVDB file was expected");
    }
    [[noreturn]] void damaged(const std::string& what) const {
        throw UserError(path_.string() + ": damaged OpenVDB file (" + what + " near byte " + std::to_string(pos_) +
                        "); rewrite it with dmap convert or vdb_tool");
    }
    const std::filesystem::path& path() const { return path_; }

private:
    const uint8_t* base_;
    size_t size_;
    size_t pos_ = 0;
    const std::filesystem::path& path_;
};

/// Set bits of `words` 64-bit mask words at p (file bytes: any alignment). By
/// hand (SWAR): the x86-64 baseline has no popcnt instruction, and
/// __builtin_popcountll becomes a libgcc call per word of the serial leaf scan.
uint32_t popcount(const void* p, size_t words) {
    uint32_t n = 0;
    for (size_t i = 0; i < words; ++i) {
        uint64_t w;
        std::memcpy(&w, static_cast<const uint8_t*>(p) + 8 * i, sizeof w);
        w -= (w >> 1) & 0x5555555555555555ull;
        w = (w & 0x3333333333333333ull) + ((w >> 2) & 0x3333333333333333ull);
        w = (w + (w >> 4)) & 0x0F0F0F0F0F0F0F0Full;
        n += uint32_t((w * 0x0101010101010101ull) >> 56);
    }
    return n;
}
bool bitOn(const uint8_t* mask, uint32_t i) { return (mask[i >> 3] >> (i & 7)) & 1u; }

/// One compressed value array (io::readCompressedValues), located by the serial
/// scan and decoded later (possibly in parallel).
struct ValueRecord {
    int8_t meta = NO_MASK_AND_ALL_VALS;
    float inactive0 = 0.f, inactive1 = 0.f; // file values, if stored
    const uint8_t* selection = nullptr;     // selection mask (count/8 bytes), if stored
    const uint8_t* data = nullptr;          // values: raw, or a zip/blosc chunk
    size_t dataBytes = 0;                   // bytes at data (chunk without its size prefix)
    bool compressedChunk = false;           // data is zip/blosc compressed (else raw)
    uint32_t storedCount = 0;               // values stored (active ones when mask-compressed)
};

/// Parses the layout of one value array of `count` values with value mask
/// `valueMask` (count/8 bytes), leaving the cursor after it.
ValueRecord scanValues(Cursor& c, uint32_t count, const uint8_t* valueMask, uint32_t compression, bool half) {
    ValueRecord r;
    const bool maskCompressed = compression & kActiveMask;
    r.meta = c.get<int8_t>();
    if (r.meta < NO_MASK_OR_INACTIVE_VALS || r.meta > NO_MASK_AND_ALL_VALS) c.damaged("unknown node metadata " + std::to_string(r.meta));
    if (r.meta == NO_MASK_AND_ONE_INACTIVE_VAL || r.meta == MASK_AND_ONE_INACTIVE_VAL || r.meta == MASK_AND_TWO_INACTIVE_VALS) {
        r.inactive0 = c.get<float>(); // inactive values are stored as full floats, also with half storage
        if (r.meta == MASK_AND_TWO_INACTIVE_VALS) r.inactive1 = c.get<float>();
    }
    if (r.meta == MASK_AND_NO_INACTIVE_VALS || r.meta == MASK_AND_ONE_INACTIVE_VAL || r.meta == MASK_AND_TWO_INACTIVE_VALS)
        r.selection = c.take(count / 8);
    r.storedCount = count;
    if (maskCompressed && r.meta != NO_MASK_AND_ALL_VALS)
        r.storedCount = popcount(valueMask, count / 64);
    const size_t rawBytes = size_t(r.storedCount) * (half ? 2 : 4);
    if (half && r.storedCount == 0) {
        // HalfReader/HalfWriter store nothing at all (not even a chunk size) for no values.
    } else if (compression & (kZip | kBlosc)) {
        const int64_t n = c.get<int64_t>();
        if (n <= 0) {
            if (uint64_t(-n) != rawBytes) c.damaged("chunk of " + std::to_string(-n) + " bytes, " + std::to_string(rawBytes) + " expected");
            r.dataBytes = rawBytes;
        } else {
            r.dataBytes = size_t(n);
            r.compressedChunk = true;
        }
    } else {
        r.dataBytes = rawBytes;
    }
    r.data = c.take(r.dataBytes);
    return r;
}

/// Decodes a value array into dst[count] exactly as io::readCompressedValues.
/// `mask` is the node's value mask; `background` the tree's.
void decodeValues(const ValueRecord& r, float* dst, uint32_t count, const uint8_t* mask, uint32_t compression,
                  bool half, float background, const Cursor& c) {
    // Stored values land in `tmp` first when they are fewer than count (or half).
    thread_local std::vector<uint8_t> scratch;
    const size_t rawBytes = size_t(r.storedCount) * (half ? 2 : 4);
    const bool direct = !half && r.storedCount == count;
    if (scratch.size() < rawBytes) scratch.resize(rawBytes);
    uint8_t* raw = direct ? reinterpret_cast<uint8_t*>(dst) : scratch.data();
    if (rawBytes == 0) {
        // Nothing stored (every value inactive): the metadata's inactive values fill it below.
    } else if (!r.compressedChunk) {
        std::memcpy(raw, r.data, rawBytes);
    } else if (compression & kBlosc) {
        size_t nbytes = 0, cbytes = 0, blocksize = 0;
        if (r.dataBytes < BLOSC_MIN_HEADER_LENGTH) c.damaged("blosc chunk too short");
        blosc_cbuffer_sizes(r.data, &nbytes, &cbytes, &blocksize);
        if (nbytes != rawBytes || cbytes > r.dataBytes) c.damaged("blosc chunk sizes do not match");
        if (blosc_decompress_ctx(r.data, raw, rawBytes, 1) != int(rawBytes)) c.damaged("blosc chunk does not decompress");
    } else {
        uLongf n = uLongf(rawBytes);
        if (uncompress(raw, &n, r.data, uLong(r.dataBytes)) != Z_OK || n != rawBytes) c.damaged("zip chunk does not decompress");
    }
    float* vals = reinterpret_cast<float*>(raw);
    if (half) {
        // Widen in place from the back when direct, else into a float scratch.
        thread_local std::vector<float> wide;
        if (wide.size() < r.storedCount) wide.resize(r.storedCount);
        const auto* h = reinterpret_cast<const uint16_t*>(raw);
        float* out = r.storedCount == count ? dst : wide.data();
        for (uint32_t i = 0; i < r.storedCount; ++i) out[i] = vdbformat::halfToFloat(h[i]);
        vals = out;
    }
    if (r.storedCount == count) {
        if (vals != dst) std::memcpy(dst, vals, size_t(count) * 4);
        return;
    }
    const float in1 = r.meta == MASK_AND_TWO_INACTIVE_VALS ? r.inactive1 : background;
    float in0 = r.meta == NO_MASK_OR_INACTIVE_VALS ? background : -background;
    if (r.meta == NO_MASK_AND_ONE_INACTIVE_VAL || r.meta == MASK_AND_ONE_INACTIVE_VAL || r.meta == MASK_AND_TWO_INACTIVE_VALS)
        in0 = r.inactive0;
    // Per 64-value word of the mask: a full word is one copy; otherwise the
    // inactive values first (selects, vectorised), then the active ones by their
    // set bits: a value-by-value branch on the mask mispredicts at every band edge.
    uint32_t t = 0;
    for (uint32_t w = 0; w < count / 64; ++w) {
        uint64_t m, sel = 0;
        std::memcpy(&m, mask + 8 * w, 8);
        if (r.selection) std::memcpy(&sel, r.selection + 8 * w, 8);
        float* d = dst + 64 * w;
        if (m == ~uint64_t(0)) {
            std::memcpy(d, vals + t, 64 * sizeof(float));
            t += 64;
            continue;
        }
        if (!sel) {
            std::fill_n(d, 64, in0);
        } else {
#if defined(__SSE2__)
            const __m128i bit = _mm_set_epi32(8, 4, 2, 1);
            const __m128 v0 = _mm_set1_ps(in0), v1 = _mm_set1_ps(in1);
            for (uint32_t b = 0; b < 64; b += 4) {
                const __m128i on = _mm_cmpeq_epi32(_mm_and_si128(_mm_set1_epi32(int((sel >> b) & 15u)), bit), bit);
                const __m128 k = _mm_castsi128_ps(on);
                _mm_storeu_ps(d + b, _mm_or_ps(_mm_and_ps(k, v1), _mm_andnot_ps(k, v0)));
            }
#else
            for (uint32_t b = 0; b < 64; ++b) d[b] = (sel >> b) & 1u ? in1 : in0;
#endif
        }
        for (; m; m &= m - 1) d[__builtin_ctzll(m)] = vals[t++];
    }
}

/// io::DelayedLoadMetadata's value (io::File's per-leaf masks and chunk sizes),
/// which OpenVDB parses by its own counts and Blosc headers, not by the size
/// prefix: it must fill exactly its `bytes`, each Blosc chunk holding what the
/// count says.
void checkDelayedLoad(const Cursor& c, const uint8_t* p, uint32_t bytes) {
    uint32_t at = 0;
    auto u32 = [&] {
        if (bytes - at < 4) c.damaged("delayed-load metadata shorter than its counts");
        uint32_t v;
        std::memcpy(&v, p + at, 4);
        at += 4;
        return v;
    };
    auto array = [&](uint32_t stored, uint64_t raw) {
        if (stored == 0) {
            if (raw > bytes - at) c.damaged("delayed-load metadata shorter than its arrays");
            at += uint32_t(raw);
            return;
        }
        size_t nbytes = 0, cbytes = 0, blocksize = 0;
        if (stored < BLOSC_MIN_HEADER_LENGTH || stored > bytes - at) c.damaged("delayed-load metadata chunk out of bounds");
        blosc_cbuffer_sizes(p + at, &nbytes, &cbytes, &blocksize);
        // (OpenVDB reserves what the header says, plus padding, then decompresses `raw` bytes)
        if (nbytes < raw || nbytes > raw + 65536 || cbytes > stored) c.damaged("delayed-load metadata chunk sizes do not match");
        at += stored;
    };
    const uint32_t count = u32();
    array(u32(), count);                      // masks, one byte each
    const uint32_t sizes = u32();
    if (sizes != 0xFFFFFFFFu) array(sizes, uint64_t(count) * 8); // chunk sizes, int64 each
    if (at != bytes) c.damaged("delayed-load metadata of " + std::to_string(bytes) + " bytes holds " + std::to_string(at));
}

/// Skips a MetaMap (count, then name, type name, size-prefixed value), keeping
/// the "name", "class" and "dmap:reference" strings.
/// halfFloat (if given): the "is_saved_as_half_float" bool (-1 if absent), which is
/// what OpenVDB's Grid::readTopology/readBuffers decode by (not the type's suffix).
void readMeta(Cursor& c, std::string* name, std::string* cls, std::string* reference = nullptr, int* halfFloat = nullptr) {
    const uint32_t n = c.get<uint32_t>();
    for (uint32_t i = 0; i < n; ++i) {
        const std::string key = c.str();
        const std::string type = c.str();
        const uint32_t bytes = c.get<uint32_t>();
        // OpenVDB reads a typed value by its type's size whatever the prefix says,
        // and the rest of the file out of step.
        static const std::pair<const char*, uint32_t> kSized[] = {
            {"bool", 1},   {"int32", 4},  {"int64", 8},  {"float", 4},  {"double", 8}, {"vec2i", 8},
            {"vec2s", 8},  {"vec2d", 16}, {"vec3i", 12}, {"vec3s", 12}, {"vec3d", 24}, {"vec4i", 16},
            {"vec4s", 16}, {"vec4d", 32}, {"mat4s", 64}, {"mat4d", 128}};
        for (const auto& [t, size] : kSized)
            if (type == t && bytes != size)
                c.damaged("metadata \"" + key + "\" of type " + type + " holds " + std::to_string(bytes) + " bytes, not " +
                          std::to_string(size));
        const auto* p = c.take(bytes);
        if (type == "__delayedload" && bytes > 0) checkDelayedLoad(c, p, bytes);
        if (halfFloat && key == "is_saved_as_half_float") {
            if (type != "bool") c.damaged("metadata \"is_saved_as_half_float\" of type " + type + ", not bool");
            *halfFloat = p[0] != 0;
        }
        if (type == "string") {
            if (name && key == "name") *name = std::string(reinterpret_cast<const char*>(p), bytes);
            if (cls && key == "class") *cls = std::string(reinterpret_cast<const char*>(p), bytes);
            if (reference && key == "dmap:reference") *reference = std::string(reinterpret_cast<const char*>(p), bytes);
        }
    }
}

/// A grid descriptor's head (GridDescriptor::read up to its end offset): names, the
/// type with its half-float suffix split off, and the end offset, which must lie
/// inside the file when the file has offsets.
struct DescriptorHead {
    std::string unique, type, parent;
    bool half = false;
    int64_t endPos = 0;
};

DescriptorHead readDescriptorHead(Cursor& c, bool hasOffsets) {
    DescriptorHead d;
    d.unique = c.str();
    d.type = c.str();
    d.parent = c.str();
    const std::string& t = d.type;
    if (t.size() > kHalfSuffix.size() && t.compare(t.size() - kHalfSuffix.size(), kHalfSuffix.size(), kHalfSuffix) == 0) {
        d.half = true;
        d.type.resize(t.size() - kHalfSuffix.size());
    }
    c.take(2 * sizeof(int64_t)); // grid and block positions
    d.endPos = c.get<int64_t>();
    // Every grid must end inside the file before anything of it is decoded.
    if (hasOffsets && d.endPos < int64_t(c.pos())) c.damaged("grid descriptor ends at byte " + std::to_string(d.endPos));
    if (hasOffsets && uint64_t(d.endPos) > c.size()) c.truncated(size_t(d.endPos) - c.pos());
    return d;
}

using Coord = openvdb::math::Coord;
using Mat4d = openvdb::math::Mat4d;
using Vec3d = openvdb::math::Vec3d;

/// A linear map as the NanoVDB grid needs it: the matrix OpenVDB's
/// MapBase::getAffineMap()->getMat4() gives (index to world, row vectors) and
/// MapBase::hasUniformScale().
struct LinearMap {
    Mat4d matrix;
    bool uniformScale = true;
};

/// Parses the map of `type` as its read() in math/Maps.h consumes it (Vec3d = 24
/// bytes, Mat4d = 128) and builds what its getAffineMap() builds, with the same
/// header-only math, so the matrix is bit-identical. Other maps (the frustum,
/// nonlinear ones) and (nearly) singular matrices, which OpenVDB's AffineMap
/// refuses, are not handled.
LinearMap readMap(Cursor& c, const std::string& type) {
    auto vec = [&] {
        double v[3];
        std::memcpy(v, c.take(sizeof v), sizeof v);
        return Vec3d(v[0], v[1], v[2]);
    };
    // ScaleMap::hasUniformScale (also for the derived maps: it is final there).
    auto uniformScale = [](const Vec3d& s) {
        return openvdb::math::isApproxEqual(std::abs(s.x()), std::abs(s.y()), 5e-7) &&
               openvdb::math::isApproxEqual(std::abs(s.x()), std::abs(s.z()), 5e-7);
    };
    constexpr size_t kDerived = 4 * 3 * sizeof(double); // voxel size and three inverses, recomputed by OpenVDB too
    LinearMap m;
    if (type == "AffineMap" || type == "UnitaryMap") {
        // UnitaryMap holds an AffineMap and reads only it; it always has uniform scale.
        std::memcpy(m.matrix.asPointer(), c.take(16 * sizeof(double)), 16 * sizeof(double));
        if (type == "AffineMap") { // AffineMap::hasUniformScale
            openvdb::math::Mat3d a = m.matrix.getMat3();
            const double det = a.det();
            if (openvdb::math::isApproxEqual(det, 0.0)) {
                m.uniformScale = false;
            } else {
                a *= 1.0 / std::pow(std::abs(det), 1.0 / 3.0);
                m.uniformScale = openvdb::math::isUnitary(a);
            }
        }
    } else if (type == "ScaleMap" || type == "UniformScaleMap") {
        const Vec3d s = vec();
        c.take(kDerived);
        m.matrix = openvdb::math::scale<Mat4d>(s);
        m.uniformScale = uniformScale(s);
    } else if (type == "ScaleTranslateMap" || type == "UniformScaleTranslateMap") {
        const Vec3d t = vec(); // the translation comes first here
        const Vec3d s = vec();
        c.take(kDerived);
        m.matrix = openvdb::math::scale<Mat4d>(s);
        m.matrix.postTranslate(t); // AffineMap::accumPostTranslation
        m.uniformScale = uniformScale(s);
    } else if (type == "TranslationMap") {
        m.matrix = Mat4d::identity();
        m.matrix.setTranslation(vec());
    } else {
        throw Unsupported{};
    }
    // AffineMap::updateAcceleration throws for these.
    if (std::abs(m.matrix.getMat3().det()) < 3.0 * openvdb::math::Tolerance<double>::value()) throw Unsupported{};
    return m;
}

/// AffineMap::voxelSize(): the lengths of the images of the three index axes.
Vec3d voxelSize(const Mat4d& m) {
    const Vec3d pos = Vec3d(0, 0, 0) * m;
    return Vec3d((Vec3d(1, 0, 0) * m - pos).length(), (Vec3d(0, 1, 0) * m - pos).length(),
                 (Vec3d(0, 0, 1) * m - pos).length());
}

struct LeafRef {
    Coord origin;
    uint64_t record = 0; // file offset of its buffer (mask, then values); parsed again when decoding
    // Filled by the leaf pass from the file's value mask (LeafNode::updateBBox):
    uint8_t bboxMin[3] = {0, 0, 0}, bboxDif[3] = {0, 0, 0}; // active voxels' box, relative to origin
    uint16_t activeCount = 0;
};
struct LowerRef {
    Coord origin;
    const uint8_t* childMask = nullptr;
    const uint8_t* valueMask = nullptr;
    ValueRecord tiles; // 4096 tile values, decoded straight into the NanoVDB node
    uint32_t firstLeaf = 0;
};
struct UpperRef {
    Coord origin;
    const uint8_t* childMask = nullptr;
    const uint8_t* valueMask = nullptr;
    ValueRecord tiles; // 32768 tile values
    uint32_t firstLower = 0;
};
struct RootEntry {
    Coord key;
    bool child = false;
    bool active = false;
    float value = 0.f;
    uint32_t upper = 0; // index into uppers when child
};

template <class NodeRef>
void readInternal(Cursor& c, NodeRef& n, uint32_t dim3, uint32_t compression, bool half) {
    n.childMask = c.take(dim3 / 8);
    n.valueMask = c.take(dim3 / 8);
    n.tiles = scanValues(c, dim3, n.valueMask, compression, half);
}

/// Global origin of child `i` of a node at `origin` (InternalNode::offsetToGlobalCoord).
Coord childOrigin(const Coord& origin, uint32_t i, int log2, int childTotal) {
    const int dim = 1 << log2;
    const int x = int(i >> (2 * log2)), y = int((i >> log2) & (dim - 1)), z = int(i & (dim - 1));
    return origin + Coord(x << childTotal, y << childTotal, z << childTotal);
}

/// LeafNode::updateBBox (NanoVDB.h) and the active count, from a leaf's value
/// mask as the file stores it: what gridStats(StatsMode::BBox) would compute
/// from the node, without touching the node (a lazily decoded leaf is not written
/// yet).
void leafBBox(const uint8_t* mask, LeafRef& lf) {
    uint64_t w[8];
    std::memcpy(w, mask, sizeof w);
    lf.activeCount = uint16_t(popcount(mask, 8));
    if (!lf.activeCount) return;
    uint64_t word64 = w[0];
    uint32_t xmin = word64 ? 0u : 8u, xmax = xmin;
    for (uint32_t i = 1; i < 8; ++i)
        if (w[i]) {
            word64 |= w[i];
            if (xmin == 8) xmin = i;
            xmax = i;
        }
    uint32_t byte = 0; // bit z: some voxel with that z is active
    for (int b = 0; b < 8; ++b) byte |= uint32_t(word64 >> (8 * b)) & 0xFFu;
    const uint32_t ymin = uint32_t(__builtin_ctzll(word64)) >> 3, ymax = uint32_t(63 - __builtin_clzll(word64)) >> 3;
    const uint32_t zmin = uint32_t(__builtin_ctz(byte)), zmax = uint32_t(31 - __builtin_clz(byte));
    lf.bboxMin[0] = uint8_t(xmin), lf.bboxMin[1] = uint8_t(ymin), lf.bboxMin[2] = uint8_t(zmin);
    lf.bboxDif[0] = uint8_t(xmax - xmin), lf.bboxDif[1] = uint8_t(ymax - ymin), lf.bboxDif[2] = uint8_t(zmax - zmin);
}

/// What decoding a leaf needs: the file (bounded cursor) and the grid's format.
struct LeafCodec {
    const Cursor* file;
    uint32_t compression;
    bool half;
    float background;
    /// Leaf lf's 512 values into dst; returns its value mask (file bytes).
    const uint8_t* values(const LeafRef& lf, float* dst) const {
        Cursor lc(*file, lf.record); // a bounded cursor of its own (bounds checked by the scan)
        const uint8_t* mask = lc.take(64);
        const ValueRecord v = scanValues(lc, 512, mask, compression, half);
        decodeValues(v, dst, 512, mask, compression, half, background, *file);
        return mask;
    }
    /// The whole node, as OpenToNanoVDB::processLeafs then gridStats(BBox) write it.
    void write(const LeafRef& lf, NLeaf* leaf) const {
        auto* d = leaf->data();
        const uint8_t* mask = values(lf, d->mValues);
        d->mBBoxMin = nanovdb::Coord(lf.origin[0] + lf.bboxMin[0], lf.origin[1] + lf.bboxMin[1], lf.origin[2] + lf.bboxMin[2]);
        for (int a = 0; a < 3; ++a) d->mBBoxDif[a] = lf.bboxDif[a];
        d->mFlags = lf.activeCount ? 2u : 0u; // bit 2: the leaf has a bbox of active values
        d->mMaximum = d->mMinimum = 0.f;
        d->mStdDevi = d->mAverage = 0.f;
        std::memcpy(static_cast<void*>(&d->mValueMask), mask, 64);
    }
};

/// Signs of 512 leaf values (LazyLeaves::signs' layout: word x, bit y * 8 + z).
void signMasks(const float* v, uint64_t out[8]) {
    for (int x = 0; x < 8; ++x) {
        uint64_t w = 0;
        for (int y = 0; y < 8; ++y) w |= uint64_t(negativeBits8(v + x * 64 + y * 8)) << (8 * y);
        out[x] = w;
    }
}

/// The leaves of one grid of a mapped .vdb file, decoded on first use.
class VdbLazyLeaves final : public LazyLeaves {
public:
    VdbLazyLeaves(std::shared_ptr<const MappedFile> file, const std::filesystem::path& path, std::vector<LeafRef> leaves,
                  std::vector<uint64_t> signs, uint32_t compression, bool half, float background, NLeaf* first)
        : LazyLeaves(leaves.size(), std::move(signs), sizeof(NLeaf), first), mFile(std::move(file)), mPath(path),
          mCursor(*mFile, mPath), mLeaves(std::move(leaves)), mCodec{&mCursor, compression, half, background} {}

    std::array<int32_t, 3> origin(size_t i) const override {
        const Coord& o = mLeaves[i].origin;
        return {o[0], o[1], o[2]};
    }

private:
    void fill(size_t i, void* dst) const override { mCodec.write(mLeaves[i], static_cast<NLeaf*>(dst)); }
    std::shared_ptr<const MappedFile> mFile;
    std::filesystem::path mPath;
    Cursor mCursor;
    std::vector<LeafRef> mLeaves;
    LeafCodec mCodec;
};

/// nanovdb::gridStats(grid, StatsMode::BBox) (util/GridStats.h) from the leaves'
/// boxes the leaf pass computed, so that leaves need not be written yet: per
/// internal node the union of its active tiles and its children's boxes, flag 1
/// (empty) or 2 (has a box); the root's union; the world box and the grid's flags.
template <class LowerAt, class UpperAt>
void bboxStats(NGrid* grid, const std::vector<LeafRef>& leaves, const std::vector<LowerRef>& lowers,
               const std::vector<UpperRef>& uppers, const std::vector<RootEntry>& root, LowerAt lowerAt, UpperAt upperAt,
               bool threaded) {
    using nanovdb::CoordBBox;
    auto grow = [](CoordBBox& b, const nanovdb::Coord& lo, const nanovdb::Coord& hi) {
        b[0].minComponent(lo);
        b[1].maxComponent(hi);
    };
    auto tiles = [&](CoordBBox& b, const auto& ref, uint32_t dim3, int log2, int childTotal) {
        for (uint32_t n = 0; n < dim3; ++n)
            if (bitOn(ref.valueMask, n)) {
                const Coord o = childOrigin(ref.origin, n, log2, childTotal);
                grow(b, nanovdb::Coord(o[0], o[1], o[2]), nanovdb::Coord(o[0], o[1], o[2]).offsetBy((1 << childTotal) - 1));
            }
    };
    auto finish = [](auto* node, const CoordBBox& b) {
        auto* d = node->data();
        d->mBBox = b;
        d->mFlags = b.empty() ? 1u : 2u; // (the node was zeroed)
    };
    auto lowerRange = [&](size_t i0, size_t i1) {
        for (size_t i = i0; i < i1; ++i) {
            CoordBBox b;
            tiles(b, lowers[i], 1u << 12, 4, 3);
            const size_t end = i + 1 < lowers.size() ? lowers[i + 1].firstLeaf : leaves.size();
            for (size_t j = lowers[i].firstLeaf; j < end; ++j) {
                const LeafRef& lf = leaves[j];
                if (!lf.activeCount) continue;
                const nanovdb::Coord lo(lf.origin[0] + lf.bboxMin[0], lf.origin[1] + lf.bboxMin[1], lf.origin[2] + lf.bboxMin[2]);
                grow(b, lo, lo.offsetBy(lf.bboxDif[0], lf.bboxDif[1], lf.bboxDif[2]));
            }
            finish(lowerAt(i), b);
        }
    };
    if (threaded)
        tbb::parallel_for(tbb::blocked_range<size_t>(0, lowers.size(), 4),
                          [&](const tbb::blocked_range<size_t>& r) { lowerRange(r.begin(), r.end()); });
    else
        lowerRange(0, lowers.size());
    std::vector<CoordBBox> upperBox(uppers.size());
    for (size_t i = 0; i < uppers.size(); ++i) {
        CoordBBox& b = upperBox[i];
        tiles(b, uppers[i], 1u << 15, 5, 7);
        const size_t end = i + 1 < uppers.size() ? uppers[i + 1].firstLower : lowers.size();
        for (size_t j = uppers[i].firstLower; j < end; ++j) {
            const CoordBBox& lb = lowerAt(j)->data()->mBBox;
            grow(b, lb[0], lb[1]);
        }
        finish(upperAt(i), b);
    }
    auto* rd = grid->tree().root().data();
    CoordBBox total;
    for (const auto& e : root) {
        if (e.child) {
            grow(total, upperBox[e.upper][0], upperBox[e.upper][1]);
        } else if (e.active) {
            const nanovdb::Coord k(e.key[0], e.key[1], e.key[2]);
            grow(total, k, k.offsetBy(int(NUpper::DIM) - 1));
        }
    }
    rd->mBBox = total; // (an empty table: CoordBBox() too; min, max and background are set)
    // GridStats::process(Grid).
    auto& gd = *grid->data();
    if (total.empty()) {
        gd.mWorldBBox = nanovdb::BBox<nanovdb::Vec3R>();
        gd.setBBoxOn(false);
    } else {
        const nanovdb::Coord mn = total[0], mx = total[1] + nanovdb::Coord(1);
        const auto& m = grid->map();
        auto& wb = gd.mWorldBBox;
        wb[0] = wb[1] = m.applyMap(nanovdb::Vec3d(mn[0], mn[1], mn[2]));
        for (int k = 1; k < 8; ++k) // the other 7 corners (min and max: the order does not matter)
            wb.expand(m.applyMap(nanovdb::Vec3d((k & 4 ? mx : mn)[0], (k & 2 ? mx : mn)[1], (k & 1 ? mx : mn)[2])));
        gd.setBBoxOn(true);
    }
    gd.setMinMaxOn(false);
    gd.setAverageOn(false);
    gd.setStdDeviationOn(false);
}

/// Tile values per upper (32^3) and lower (16^3) internal node.
constexpr uint32_t kUpperDim3 = 1u << 15, kLowerDim3 = 1u << 12;

/// A float tree as the file lists it: the root table, then every internal node and leaf
/// depth first, which is NanoVDB's breadth-first order per level.
struct TreeRefs {
    float background = 0.f;
    std::vector<RootEntry> root;
    std::vector<UpperRef> uppers;
    std::vector<LowerRef> lowers;
    std::vector<LeafRef> leaves;
};

/// A NaN or infinite value: the file is not a distance map dmap can trust.
[[noreturn]] void nonFinite(const Cursor& c, float v, const Coord& ijk) {
    std::ostringstream s;
    s << "value " << v << " at voxel (" << ijk.x() << ", " << ijk.y() << ", " << ijk.z() << ")";
    throw UserError(nonFiniteMessage(c.path().string(), "", s.str()));
}

/// A root table entry's origin: a multiple of 4096 whose node lies inside the
/// index range (so no node bound or statistic overflows int32).
void checkRootKey(const Cursor& c, const int32_t v[3], const char* what) {
    for (int a = 0; a < 3; ++a) {
        if (v[a] % 4096 != 0)
            c.damaged(std::string("root ") + what + " origin (" + std::to_string(v[0]) + ", " + std::to_string(v[1]) + ", " +
                      std::to_string(v[2]) + ") is not a multiple of 4096");
        if (v[a] < -kIndexLimit || v[a] > kIndexLimit - 4096)
            c.damaged(std::string("root ") + what + " origin (" + std::to_string(v[0]) + ", " + std::to_string(v[1]) + ", " +
                      std::to_string(v[2]) + ") lies outside the index range [-2^30, 2^30)");
    }
}

/// The topology section (RootNode/InternalNode::readTopology): root tiles, then each
/// child with its internal nodes and the origins of its leaves.
void readTopology(Cursor& c, uint32_t compression, bool half, TreeRefs& t) {
    const uint32_t numTiles = c.get<uint32_t>(), numChildren = c.get<uint32_t>();
    std::vector<RootEntry>& root = t.root;
    for (uint32_t i = 0; i < numTiles; ++i) {
        RootEntry e;
        int32_t v[3];
        std::memcpy(v, c.take(12), 12);
        checkRootKey(c, v, "tile");
        e.key = Coord(v[0], v[1], v[2]);
        e.value = c.get<float>();
        if (!std::isfinite(e.value)) nonFinite(c, e.value, e.key);
        e.active = c.get<uint8_t>() != 0;
        root.push_back(e);
    }
    std::vector<UpperRef>& uppers = t.uppers;
    std::vector<LowerRef>& lowers = t.lowers;
    std::vector<LeafRef>& leaves = t.leaves;
    // Each leaf takes at least 129 bytes of the file (two masks and a metadata
    // byte): reserving that bound never reallocates, and the pages a large
    // reservation does not use are never touched (so they cost nothing).
    leaves.reserve((c.size() - c.pos()) / 129 + 1);
    for (uint32_t i = 0; i < numChildren; ++i) {
        RootEntry e;
        int32_t v[3];
        std::memcpy(v, c.take(12), 12);
        checkRootKey(c, v, "child");
        e.key = Coord(v[0], v[1], v[2]);
        // Unaligned child keys or children out of order would make OpenVDB's
        // map order differ from the file order: not handled here.
        if ((v[0] & 4095) || (v[1] & 4095) || (v[2] & 4095)) throw Unsupported{};
        if (!uppers.empty() && !(uppers.back().origin < e.key)) throw Unsupported{};
        e.child = true;
        e.upper = uint32_t(uppers.size());
        root.push_back(e);
        uppers.emplace_back();
        UpperRef& u = uppers.back();
        u.origin = e.key;
        u.firstLower = uint32_t(lowers.size());
        readInternal(c, u, kUpperDim3, compression, half);
        for (uint32_t j = 0; j < kUpperDim3; ++j) {
            if (!bitOn(u.childMask, j)) continue;
            lowers.emplace_back();
            LowerRef& l = lowers.back();
            l.origin = childOrigin(u.origin, j, 5, 7);
            l.firstLeaf = uint32_t(leaves.size());
            readInternal(c, l, kLowerDim3, compression, half);
            for (uint32_t k = 0; k < kLowerDim3; ++k) {
                if (!bitOn(l.childMask, k)) continue;
                LeafRef lf;
                lf.origin = childOrigin(l.origin, k, 4, 3);
                c.take(64); // topology mask (the buffer section repeats it; io::Stream uses that one)
                leaves.push_back(lf);
            }
        }
    }
}

/// The buffer section: every leaf again, depth first: value mask, then its values.
/// A chain of dependent reads (each record's size gives the next record), most
/// of them cache misses: the stream ahead is prefetched (kScanPrefetchBytes).
void scanLeafBuffers(Cursor& c, uint32_t compression, bool half, std::vector<LeafRef>& leaves) {
    size_t ahead = c.pos();
    for (auto& lf : leaves) {
        lf.record = c.pos();
        for (const size_t want = std::min(c.size(), c.pos() + kScanPrefetchBytes); ahead < want; ahead += 64)
            __builtin_prefetch(c.base() + ahead);
        scanValues(c, 512, c.take(64), compression, half);
    }
}

/// Root table in OpenVDB's std::map order; a repeated key is not handled.
void sortRootTable(std::vector<RootEntry>& root) {
    std::stable_sort(root.begin(), root.end(), [](const RootEntry& a, const RootEntry& b) { return a.key < b.key; });
    for (size_t i = 1; i < root.size(); ++i)
        if (root[i].key == root[i - 1].key) throw Unsupported{};
}

/// The NanoVDB grid buffer of a tree, laid out as OpenToNanoVDB::initHandle does, and
/// its nodes by index.
struct NanoNodes {
    uint8_t* base = nullptr;
    uint64_t oTree = 0, oRoot = 0, oUpper = 0, oLower = 0, oLeaf = 0, total = 0;

    explicit NanoNodes(const TreeRefs& t) {
        oTree = NGrid::memUsage();
        oRoot = oTree + NTree::memUsage();
        oUpper = oRoot + NRoot::memUsage(uint32_t(t.root.size()));
        oLower = oUpper + t.uppers.size() * NUpper::memUsage();
        oLeaf = oLower + t.lowers.size() * NLower::memUsage();
        total = oLeaf + t.leaves.size() * sizeof(NLeaf);
    }
    NGrid* grid() const { return reinterpret_cast<NGrid*>(base); }
    NTree* tree() const { return reinterpret_cast<NTree*>(base + oTree); }
    NRoot* root() const { return reinterpret_cast<NRoot*>(base + oRoot); }
    NUpper* upperAt(size_t i) const { return reinterpret_cast<NUpper*>(base + oUpper + i * NUpper::memUsage()); }
    NLower* lowerAt(size_t i) const { return reinterpret_cast<NLower*>(base + oLower + i * NLower::memUsage()); }
    NLeaf* leafAt(size_t i) const { return reinterpret_cast<NLeaf*>(base + oLeaf + i * sizeof(NLeaf)); }
};

/// Leaves (processLeafs): all 512 values, decoded in parallel; with signs (lazy leaves),
/// only their signs, from values decoded into a scratch that stays in cache.
void writeLeaves(const Cursor& c, const LeafCodec& codec, std::vector<LeafRef>& leaves, const NanoNodes& n,
                 uint64_t* signs) {
    auto leafRange = [&](size_t b, size_t e) {
        alignas(16) float scratch[512];
        for (size_t i = b; i < e; ++i) {
            LeafRef& lf = leaves[i];
            leafBBox(c.base() + lf.record, lf);
            const float* values = scratch;
            if (signs) {
                codec.values(lf, scratch);
                signMasks(scratch, &signs[i * 8]);
            } else {
                codec.write(lf, n.leafAt(i));
                values = n.leafAt(i)->data()->mValues;
            }
            if (const size_t k = firstNonFinite(values, 512); k < 512)
                nonFinite(c, values[k], lf.origin.offsetBy(int(k >> 6), int(k >> 3 & 7), int(k & 7)));
        }
    };
    constexpr size_t kLeafGrain = 64; // leaves per task: ~140 KB of output each
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), kLeafGrain),
                      [&](const tbb::blocked_range<size_t>& r) { leafRange(r.begin(), r.end()); });
}

/// An internal node (processNodes): zeroed (the tile union then has no stray bytes),
/// origin, masks, tile values, child offsets.
template <class Node, class Ref, class ChildAt>
void fillInternal(Node* node, const Ref& ref, ChildAt childAt, uint32_t firstChild, uint32_t dim3, const LeafCodec& codec) {
    thread_local std::vector<float> tiles;
    tiles.resize(dim3);
    decodeValues(ref.tiles, tiles.data(), dim3, ref.valueMask, codec.compression, codec.half, codec.background, *codec.file);
    if (const size_t k = firstNonFinite(tiles.data(), dim3); k < dim3) nonFinite(*codec.file, tiles[k], Coord(ref.origin[0], ref.origin[1], ref.origin[2]));
    auto* d = node->data();
    std::memset(static_cast<void*>(d), 0, Node::memUsage());
    d->mBBox[0] = nanovdb::Coord(ref.origin[0], ref.origin[1], ref.origin[2]);
    std::memcpy(static_cast<void*>(&d->mValueMask), ref.valueMask, dim3 / 8);
    std::memcpy(static_cast<void*>(&d->mChildMask), ref.childMask, dim3 / 8);
    uint32_t child = firstChild;
    for (uint32_t n = 0; n < dim3; ++n) {
        if (bitOn(ref.childMask, n)) d->setChild(n, childAt(child++));
        else d->setValue(n, tiles[n]);
    }
}

/// Root (processRoot; the float root has padding, so it is zeroed first); returns the
/// active root tiles.
uint32_t writeRoot(const NanoNodes& n, const std::vector<RootEntry>& root, float background) {
    auto* rd = n.root()->data();
    std::memset(static_cast<void*>(rd), 0, NRoot::memUsage(uint32_t(root.size())));
    rd->mBackground = background;
    rd->mMinimum = rd->mMaximum = background;
    rd->mBBox.min() = nanovdb::Coord::max();
    rd->mBBox.max() = nanovdb::Coord::min();
    uint32_t activeRootTiles = 0;
    for (const auto& e : root) {
        auto* t = rd->tile(rd->mTableSize++);
        const nanovdb::Coord k(e.key[0], e.key[1], e.key[2]);
        if (e.child) {
            t->setChild(k, n.upperAt(e.upper), rd);
        } else {
            t->setValue(k, e.active, e.value);
            activeRootTiles += e.active ? 1u : 0u;
        }
    }
    return activeRootTiles;
}

/// Tree (processTree): root, first nodes, node, tile and active voxel counts.
void writeTree(const NanoNodes& n, const TreeRefs& t, uint32_t activeRootTiles) {
    auto* td = n.tree()->data();
    std::memset(static_cast<void*>(td), 0, NTree::memUsage());
    td->setRoot(n.root());
    td->setFirstNode(t.uppers.empty() ? nullptr : n.upperAt(0));
    td->setFirstNode(t.lowers.empty() ? nullptr : n.lowerAt(0));
    td->setFirstNode(t.leaves.empty() ? nullptr : n.leafAt(0));
    td->mNodeCount[0] = uint32_t(t.leaves.size());
    td->mNodeCount[1] = uint32_t(t.lowers.size());
    td->mNodeCount[2] = uint32_t(t.uppers.size());
    uint32_t lowerTiles = 0, upperTiles = 0;
    for (const auto& l : t.lowers) lowerTiles += popcount(l.valueMask, kLowerDim3 / 64);
    for (const auto& u : t.uppers) upperTiles += popcount(u.valueMask, kUpperDim3 / 64);
    uint64_t voxels = 0;
    for (const auto& lf : t.leaves) voxels += lf.activeCount;
    td->mTileCount[0] = lowerTiles;
    td->mTileCount[1] = upperTiles;
    td->mTileCount[2] = activeRootTiles;
    td->mVoxelCount = voxels + uint64_t(lowerTiles) * NLeaf::NUM_VALUES + uint64_t(upperTiles) * NLower::NUM_VALUES +
                      uint64_t(activeRootTiles) * NUpper::NUM_VALUES;
}

/// Grid (processGrid): header, name, class, voxel size and map; no checksum.
void writeGridData(const NanoNodes& n, const std::string& name, const std::string& cls, const LinearMap& map) {
    auto* gd = n.grid()->data();
    std::memset(static_cast<void*>(gd), 0, NGrid::memUsage());
    gd->mMagic = NANOVDB_MAGIC_NUMBER;
    gd->mChecksum = ~uint64_t(0); // updateChecksum(ChecksumMode::Disable): GridChecksum::EMPTY
    gd->mVersion = nanovdb::Version();
    gd->mFlags = static_cast<uint32_t>(nanovdb::GridFlags::IsBreadthFirst);
    gd->mGridIndex = 0;
    gd->mGridCount = 1;
    gd->mGridSize = n.total;
    std::strncpy(gd->mGridName, name.c_str(), nanovdb::GridData::MaxNameSize - 1);
    gd->mWorldBBox = nanovdb::BBox<nanovdb::Vec3R>();
    if (cls == kLevelSetClass) gd->mGridClass = nanovdb::GridClass::LevelSet;
    else if (cls == "fog volume") gd->mGridClass = nanovdb::GridClass::FogVolume;
    else if (cls == "staggered") gd->mGridClass = nanovdb::GridClass::Staggered;
    else gd->mGridClass = nanovdb::GridClass::Unknown;
    gd->mGridType = nanovdb::GridType::Float;
    const Vec3d vs = voxelSize(map.matrix);
    if (map.uniformScale) gd->mVoxelSize = nanovdb::Vec3R(vs[0]);
    else gd->mVoxelSize = vs;
    gd->mMap.set(map.matrix, map.matrix.inverse(), 1.0);
}

/// lazy: the leaves are left unwritten and *lazyOut decodes them (see
/// core/grid/lazy_leaves.h); else every leaf is written here.
NanoHandle readFloatGrid(Cursor& c, uint32_t compression, bool half, const std::string& name, const std::string& cls,
                         const LinearMap& map, bool threaded, const std::shared_ptr<const MappedFile>& file,
                         std::shared_ptr<LazyLeaves>* lazyOut) {
    if (c.get<int32_t>() != 1) throw Unsupported{}; // buffer count: always 1 since OpenVDB 3
    TreeRefs t;
    t.background = c.get<float>();
    if (!std::isfinite(t.background)) nonFinite(c, t.background, Coord(0));
    readTopology(c, compression, half, t);
    scanLeafBuffers(c, compression, half, t.leaves);
    sortRootTable(t.root);

    NanoNodes n(t);
    checkMemoryBudget(double(n.total), c.path().string() + ": NanoVDB grid \"" + name + "\" of " + formatBytes(double(n.total)),
                      "render a smaller grid or raise DMAP_MEMORY_LIMIT_MB");
    auto buffer = nanovdb::HostBuffer::create(n.total);
    // First touch of fresh pages dominates the decode: huge pages take far fewer
    // faults. (Lazily decoded leaves go to an arena: their part stays untouched.)
    adviseHugePages(buffer.data(), n.total);
    n.base = buffer.data();

    const LeafCodec codec{&c, compression, half, t.background};
    std::vector<uint64_t> signs(lazyOut ? t.leaves.size() * 8 : 0);
    auto run = [&] {
        writeLeaves(c, codec, t.leaves, n, lazyOut ? signs.data() : nullptr);
        tbb::parallel_for(size_t(0), t.lowers.size(), [&](size_t i) {
            fillInternal(n.lowerAt(i), t.lowers[i], [&](size_t j) { return n.leafAt(j); }, t.lowers[i].firstLeaf, kLowerDim3,
                         codec);
        });
        tbb::parallel_for(size_t(0), t.uppers.size(), [&](size_t i) {
            fillInternal(n.upperAt(i), t.uppers[i], [&](size_t j) { return n.lowerAt(j); }, t.uppers[i].firstLower,
                         kUpperDim3, codec);
        });
        const uint32_t activeRootTiles = writeRoot(n, t.root, t.background);
        writeTree(n, t, activeRootTiles);
        writeGridData(n, name, cls, map);
        bboxStats(n.grid(), t.leaves, t.lowers, t.uppers, t.root, [&](size_t i) { return n.lowerAt(i); },
                  [&](size_t i) { return n.upperAt(i); }, threaded);
    };
    if (threaded) {
        run();
    } else {
        tbb::task_arena one(1);
        one.execute(run);
    }
    if (lazyOut) {
        auto lazy = std::make_shared<VdbLazyLeaves>(file, c.path(), std::move(t.leaves), std::move(signs), compression, half,
                                                    t.background, n.leafAt(0));
        *lazyOut = std::move(lazy);
    }
    return NanoHandle(std::move(buffer));
}

std::vector<DirectGrid> parse(const std::shared_ptr<const MappedFile>& file, const std::filesystem::path& path, bool threaded,
                              bool lazy) {
    Cursor c(*file, path);
    if (c.get<int64_t>() != kVdbMagic) throw Unsupported{}; // not a VDB file: readVdb says so
    if (c.get<uint32_t>() != kFileVersion) throw Unsupported{};
    c.get<uint32_t>(); // library major version
    c.get<uint32_t>(); // library minor version
    const bool hasOffsets = c.get<uint8_t>() != 0;
    const auto* uuid = c.take(kUuidChars);
    for (int i = 0; i < kUuidChars; ++i)
        if (!std::isxdigit(uuid[i]) && uuid[i] != '-') throw Unsupported{};
    readMeta(c, nullptr, nullptr); // file metadata
    const int32_t count = c.get<int32_t>();
    if (count < 0) c.damaged("negative grid count");
    std::vector<DirectGrid> out;
    for (int32_t g = 0; g < count; ++g) {
        // (the grid name comes from its metadata, as io::Stream, not the unique name)
        const DescriptorHead d = readDescriptorHead(c, hasOffsets);
        if (!d.parent.empty()) throw Unsupported{}; // instanced grid
        const std::string& type = d.type;
        const bool half = d.half;
        const int64_t endPos = d.endPos;
        const char* valueType = vdbformat::registeredValueType(type);
        if (!valueType) throw Unsupported{};
        DirectGrid dg;
        dg.valueType = valueType;
        const uint32_t compression = c.get<uint32_t>();
        if (compression & ~(kZip | kActiveMask | kBlosc)) throw Unsupported{};
        std::string cls;
        int halfMeta = -1;
        readMeta(c, &dg.name, &cls, &dg.reference, &halfMeta);
        if ((halfMeta == 1) != half) c.damaged("the grid type's half-float suffix and its is_saved_as_half_float metadata disagree");
        if (dg.name.size() >= size_t(nanovdb::GridData::MaxNameSize)) throw Unsupported{}; // long names: blind data
        dg.gridClass = vdbformat::gridClassName(cls);
        if (type != kFloatTree) {
            if (!hasOffsets) throw Unsupported{}; // cannot skip a grid we do not parse
            c.seek(size_t(endPos));
            out.push_back(std::move(dg));
            continue;
        }
        const LinearMap map = readMap(c, c.str());
        dg.uniformVoxels = map.uniformScale;
        dg.nano = readFloatGrid(c, compression, half, dg.name, dg.gridClass, map, threaded, file, lazy ? &dg.lazy : nullptr);
        if (hasOffsets && c.pos() != size_t(endPos)) c.damaged("grid ends at byte " + std::to_string(c.pos()) + ", its descriptor says " + std::to_string(endPos));
        out.push_back(std::move(dg));
    }
    return out;
}

// ---------------------------------------------------------------- checkVdbStructure

/// How a tree type's values lie in the file: full size (root tiles, background,
/// inactive values), stored size (values; half storage), and the leaf buffer.
struct ValueFormat {
    enum Leaf { Values, Bool, Mask };
    uint32_t full = 0, stored = 0;
    Leaf leaf = Values;
};

/// The registered tree types with fixed-size values (openvdb.h's GridTypes, less
/// the point grids); std::nullopt for the others.
std::optional<ValueFormat> valueFormat(const std::string& tree, bool half) {
    static const struct { const char* tree; uint32_t full, half; ValueFormat::Leaf leaf; } kTypes[] = {
        {"Tree_float_5_4_3", 4, 2, ValueFormat::Values}, {"Tree_double_5_4_3", 8, 2, ValueFormat::Values},
        {"Tree_int32_5_4_3", 4, 4, ValueFormat::Values}, {"Tree_int64_5_4_3", 8, 8, ValueFormat::Values},
        {"Tree_vec3i_5_4_3", 12, 12, ValueFormat::Values}, {"Tree_vec3s_5_4_3", 12, 6, ValueFormat::Values},
        {"Tree_vec3d_5_4_3", 24, 6, ValueFormat::Values}, {"Tree_bool_5_4_3", 1, 1, ValueFormat::Bool},
        {"Tree_mask_5_4_3", 1, 1, ValueFormat::Mask}};
    for (const auto& t : kTypes)
        if (tree == t.tree) return ValueFormat{t.full, half ? t.half : t.full, t.leaf};
    return std::nullopt;
}

/// io::readCompressedValues' layout for `count` values, every size checked
/// against the file and against what the value mask implies.
void skipValues(Cursor& c, uint32_t count, const uint8_t* valueMask, uint32_t compression, const ValueFormat& f) {
    const int8_t meta = c.get<int8_t>();
    if (meta < NO_MASK_OR_INACTIVE_VALS || meta > NO_MASK_AND_ALL_VALS) c.damaged("unknown node metadata " + std::to_string(meta));
    if (meta == NO_MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_TWO_INACTIVE_VALS) {
        c.take(f.full);
        if (meta == MASK_AND_TWO_INACTIVE_VALS) c.take(f.full);
    }
    if (meta == MASK_AND_NO_INACTIVE_VALS || meta == MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_TWO_INACTIVE_VALS) c.take(count / 8);
    uint32_t stored = count;
    if ((compression & kActiveMask) && meta != NO_MASK_AND_ALL_VALS) stored = popcount(valueMask, count / 64);
    const uint64_t rawBytes = uint64_t(stored) * f.stored;
    if (f.stored != f.full && stored == 0) return; // HalfReader: nothing at all
    if (!(compression & (kZip | kBlosc))) {
        c.take(rawBytes);
        return;
    }
    const int64_t n = c.get<int64_t>();
    if (n <= 0) {
        // (OpenVDB reads -n raw bytes into the values before it compares the sizes)
        if (n == std::numeric_limits<int64_t>::min() || uint64_t(-n) != rawBytes)
            c.damaged("uncompressed chunk of " + std::to_string(n == std::numeric_limits<int64_t>::min() ? n : -n) + " bytes, " +
                      std::to_string(rawBytes) + " expected");
        c.take(rawBytes);
        return;
    }
    const uint8_t* chunk = c.take(size_t(n));
    if (compression & kBlosc) {
        size_t nbytes = 0, cbytes = 0, blocksize = 0;
        if (size_t(n) < BLOSC_MIN_HEADER_LENGTH) c.damaged("blosc chunk too short");
        blosc_cbuffer_sizes(chunk, &nbytes, &cbytes, &blocksize);
        if (nbytes != rawBytes || cbytes > size_t(n)) c.damaged("blosc chunk sizes do not match");
    }
}

/// One tree of a registered fixed-size type (TreeBase/RootNode/InternalNode/LeafNode
/// readTopology and readBuffers), checked without building it.
void checkTree(Cursor& c, uint32_t compression, const ValueFormat& f) {
    if (c.get<int32_t>() != 1) c.damaged("tree buffer count is not 1");
    c.take(f.full); // background
    const uint32_t numTiles = c.get<uint32_t>(), numChildren = c.get<uint32_t>();
    // Each tile takes 13 bytes and more, each child two 4 KiB masks: counts the file cannot hold stop here.
    const uint64_t left = c.size() - c.pos();
    if (uint64_t(numTiles) * (13 + f.full) > left || uint64_t(numChildren) * 8205 > left)
        c.damaged("root table of " + std::to_string(numTiles) + " tiles and " + std::to_string(numChildren) +
                  " children, more than the file's remaining " + std::to_string(left) + " bytes hold");
    std::vector<std::array<int32_t, 3>> keys;
    for (uint32_t i = 0; i < numTiles; ++i) {
        int32_t v[3];
        std::memcpy(v, c.take(12), 12);
        checkRootKey(c, v, "tile");
        keys.push_back({v[0], v[1], v[2]});
        c.take(f.full + 1);
    }
    std::vector<Coord> leafOrigins;
    for (uint32_t i = 0; i < numChildren; ++i) {
        int32_t v[3];
        std::memcpy(v, c.take(12), 12);
        checkRootKey(c, v, "child");
        keys.push_back({v[0], v[1], v[2]});
        const Coord upper(v[0], v[1], v[2]);
        const uint8_t* uChild = c.take(kUpperDim3 / 8);
        const uint8_t* uValue = c.take(kUpperDim3 / 8);
        skipValues(c, kUpperDim3, uValue, compression, f);
        for (uint32_t j = 0; j < kUpperDim3; ++j) {
            if (!bitOn(uChild, j)) continue;
            const Coord lower = childOrigin(upper, j, 5, 7);
            const uint8_t* lChild = c.take(kLowerDim3 / 8);
            const uint8_t* lValue = c.take(kLowerDim3 / 8);
            skipValues(c, kLowerDim3, lValue, compression, f);
            for (uint32_t k = 0; k < kLowerDim3; ++k) {
                if (!bitOn(lChild, k)) continue;
                c.take(64);
                leafOrigins.push_back(childOrigin(lower, k, 4, 3));
            }
        }
    }
    std::sort(keys.begin(), keys.end());
    if (std::adjacent_find(keys.begin(), keys.end()) != keys.end()) c.damaged("two root table entries have the same origin");
    for (const Coord& o : leafOrigins) {
        const uint8_t* mask = c.take(64);
        if (f.leaf == ValueFormat::Values) {
            skipValues(c, 512, mask, compression, f);
            continue;
        }
        int32_t v[3];
        std::memcpy(v, c.take(12), 12);
        if (Coord(v[0], v[1], v[2]) != o)
            c.damaged("leaf origin (" + std::to_string(v[0]) + ", " + std::to_string(v[1]) + ", " + std::to_string(v[2]) +
                      ") in the slot of (" + std::to_string(o[0]) + ", " + std::to_string(o[1]) + ", " + std::to_string(o[2]) + ")");
        if (f.leaf == ValueFormat::Bool) c.take(64);
    }
}

/// Every part of the file OpenVDB's io::Stream reads, as it reads it.
void checkStructure(const MappedFile& file, const std::filesystem::path& path) {
    Cursor c(file, path);
    if (file.size() < 8 || c.get<int64_t>() != kVdbMagic)
        throw UserError(path.string() + ": not an OpenVDB file (no \"VDB \" magic number)");
    const uint32_t version = c.get<uint32_t>();
    if (version != kFileVersion)
        throw UserError(path.string() + ": OpenVDB file format version " + std::to_string(version) +
                        "; dmap reads version 224 (OpenVDB 6 to 10): rewrite it with vdb_tool or dmap convert");
    c.take(8); // library version
    const bool hasOffsets = c.get<uint8_t>() != 0;
    c.take(kUuidChars);
    readMeta(c, nullptr, nullptr);
    const int32_t count = c.get<int32_t>();
    if (count < 0) c.damaged("negative grid count");
    std::vector<std::string> names;
    for (int32_t g = 0; g < count; ++g) {
        const DescriptorHead d = readDescriptorHead(c, hasOffsets);
        const std::string &unique = d.unique, &type = d.type, &parent = d.parent;
        const bool half = d.half;
        const int64_t endPos = d.endPos;
        if (!vdbformat::registeredValueType(type))
            throw UserError(path.string() + ": grid \"" + unique + "\" has the unknown type \"" + type +
                            "\"; OpenVDB 10 reads float, double, int32, int64, vec3i/s/d, bool, mask and point grids");
        const auto f = valueFormat(type, half);
        if (!f)
            throw UserError(path.string() + ": grid \"" + unique + "\" is a point grid (" + type +
                            "), which dmap does not read; dmap reads grids of values (level sets, fog volumes)");
        const uint32_t compression = c.get<uint32_t>();
        if (compression & ~(kZip | kActiveMask | kBlosc)) c.damaged("unknown compression bits " + std::to_string(compression));
        int halfMeta = -1;
        readMeta(c, nullptr, nullptr, nullptr, &halfMeta);
        if ((halfMeta == 1) != half) c.damaged("the grid type's half-float suffix and its is_saved_as_half_float metadata disagree");
        const std::string map = c.str();
        try {
            readMap(c, map);
        } catch (const Unsupported&) {
            throw UserError(path.string() + ": grid \"" + unique + "\" has the transform \"" + map +
                            "\" (or a singular one); dmap reads linear transforms (affine, scale, translation)");
        }
        if (!parent.empty()) {
            if (std::find(names.begin(), names.end(), parent) == names.end())
                c.damaged("grid \"" + unique + "\" is an instance of \"" + parent + "\", which comes before it in no descriptor");
        } else {
            checkTree(c, compression, *f);
        }
        if (hasOffsets && c.pos() != size_t(endPos))
            c.damaged("grid ends at byte " + std::to_string(c.pos()) + ", its descriptor says " + std::to_string(endPos));
        names.push_back(unique);
    }
}

} // namespace

void checkVdbStructure(const std::filesystem::path& path) {
    const MappedFile file(path);
    checkStructure(file, path);
}

namespace vdbformat {

const char* registeredValueType(const std::string& treeType) {
    // openvdb::GridTypes (openvdb.h): the grids openvdb::initialize() registers.
    static const std::pair<const char*, const char*> kTypes[] = {
        {"Tree_float_5_4_3", "float"},       {"Tree_double_5_4_3", "double"},
        {"Tree_int32_5_4_3", "int32"},       {"Tree_int64_5_4_3", "int64"},
        {"Tree_vec3i_5_4_3", "vec3i"},       {"Tree_vec3s_5_4_3", "vec3s"},
        {"Tree_vec3d_5_4_3", "vec3d"},       {"Tree_ptidx32_5_4_3", "ptidx32"},
        {"Tree_ptdataidx32_5_4_3", "ptdataidx32"}, {"Tree_bool_5_4_3", "bool"},
        {"Tree_mask_5_4_3", "bool"}};
    for (const auto& [tree, value] : kTypes)
        if (treeType == tree) return value;
    return nullptr;
}

std::string gridClassName(const std::string& stored) {
    // GridBase::stringToGridClass: trimmed, lower case, one of three names.
    auto space = [](unsigned char ch) { return std::isspace(ch) != 0; };
    const auto b = std::find_if_not(stored.begin(), stored.end(), space);
    const auto e = std::find_if_not(stored.rbegin(), std::string::const_reverse_iterator(b), space).base();
    std::string s(b, e);
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char ch) { return char(std::tolower(ch)); });
    return s == kLevelSetClass || s == "fog volume" || s == "staggered" ? s : "unknown";
}

float halfToFloat(uint16_t h) {
    const uint32_t sign = uint32_t(h & 0x8000u) << 16;
    uint32_t exponent = (h >> 10) & 0x1fu, mantissa = h & 0x3ffu, bits;
    if (exponent == 0x1f) {
        bits = sign | 0x7f800000u | (mantissa << 13); // infinity, NaN (payload kept)
    } else if (exponent != 0) {
        bits = sign | ((exponent + 112) << 23) | (mantissa << 13); // rebias 15 -> 127
    } else if (mantissa == 0) {
        bits = sign; // +-0
    } else {
        // Subnormal: mantissa * 2^-24, normalised for float.
        exponent = 113;
        while (!(mantissa & 0x400u)) {
            mantissa <<= 1;
            --exponent;
        }
        bits = sign | (exponent << 23) | ((mantissa & 0x3ffu) << 13);
    }
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
}

} // namespace vdbformat

bool vdbFileComplete(const std::filesystem::path& path) {
    const MappedFile file(path, false);
    Cursor c(file, path);
    try {
        if (c.get<int64_t>() != kVdbMagic) return false;
        c.take(3 * sizeof(uint32_t)); // file and library versions
        if (c.get<uint8_t>() == 0) return true; // no grid offsets (not io::File's): nothing to check against
        c.take(kUuidChars);
        readMeta(c, nullptr, nullptr);
        const int32_t count = c.get<int32_t>();
        if (count < 0) return false;
        int64_t end = int64_t(c.pos());
        for (int32_t g = 0; g < count; ++g) {
            end = readDescriptorHead(c, true).endPos; // an end outside the file throws
            c.seek(size_t(end));
        }
        return uint64_t(end) == c.size();
    } catch (const UserError&) { // a read past the end, or an end outside: cut short
        return false;
    }
}

std::optional<std::vector<DirectGrid>> readVdbDirect(const std::filesystem::path& path, bool threaded, bool lazyLeaves) {
    const auto file = std::make_shared<const MappedFile>(path);
    try {
        return parse(file, path, threaded, lazyLeaves);
    } catch (const Unsupported&) {
        return std::nullopt;
    }
}

} // namespace dmap
