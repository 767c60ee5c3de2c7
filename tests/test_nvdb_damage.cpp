// Damaged .nvdb files: real files dmap writes (float, fp16, fp8), corrupted field
// by field; every one is refused with UserError naming the file, what is wrong
// and the byte, before any NanoVDB accessor runs, and the program exits 1.
#include "cli_util.h"
#include "core/base/errors.h"
#include "vdbio/nvdb_file.h"

#include <doctest/doctest.h>
#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/IO.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <map>

using namespace dmap;
using namespace dmap::test;

namespace {

const char* kBall = R"({"objects": [{"name": "ball", "source": {"sphere": {"center": [1, 2, 3], "radius": 12}}}]})";

/// A .nvdb file's bytes and the places of its first grid's parts.
struct NvdbBytes {
    std::string bytes;
    size_t grid = 0; ///< file byte of the grid buffer
    uint64_t tree = 0, root = 0, tiles = 0, upper = 0, lower = 0, leaf = 0; ///< grid-relative
    uint32_t leafCount = 0, lowerCount = 0, upperCount = 0;
    nanovdb::GridType type = nanovdb::GridType::Unknown;

    explicit NvdbBytes(std::string b) : bytes(std::move(b)) {
        nanovdb::io::MetaData m;
        std::memcpy(&m, bytes.data() + sizeof(nanovdb::io::Header), sizeof m);
        grid = sizeof(nanovdb::io::Header) + sizeof m + m.nameSize;
        tree = sizeof(nanovdb::GridData);
        nanovdb::TreeData<3> td;
        std::memcpy(&td, bytes.data() + grid + tree, sizeof td);
        root = tree + td.mNodeOffset[3];
        tiles = root + rootDataBytes();
        leaf = tree + td.mNodeOffset[0];
        lower = tree + td.mNodeOffset[1];
        upper = tree + td.mNodeOffset[2];
        leafCount = td.mNodeCount[0];
        lowerCount = td.mNodeCount[1];
        upperCount = td.mNodeCount[2];
        std::memcpy(&type, bytes.data() + grid + offsetof(nanovdb::GridData, mGridType), sizeof type);
    }
    size_t rootDataBytes() const { return sizeof(nanovdb::NanoRoot<float>::DataType); } // the same for Fp8/Fp16 (float values)
    template <class T> void put(uint64_t gridOffset, T v) { std::memcpy(&bytes[grid + gridOffset], &v, sizeof v); }
    template <class T> T get(uint64_t gridOffset) const {
        T v;
        std::memcpy(&v, &bytes[grid + gridOffset], sizeof v);
        return v;
    }
    template <class T> void putFile(uint64_t fileOffset, T v) { std::memcpy(&bytes[fileOffset], &v, sizeof v); }
    uint64_t leafBytes() const {
        return type == nanovdb::GridType::Float  ? sizeof(nanovdb::NanoLeaf<float>)
               : type == nanovdb::GridType::Fp16 ? sizeof(nanovdb::NanoLeaf<nanovdb::Fp16>)
                                                 : sizeof(nanovdb::NanoLeaf<nanovdb::Fp8>);
    }
    /// Grid offset of internal node `i`'s table slot n (upper: level 2, lower: 1).
    uint64_t slot(int level, uint32_t i, uint32_t n) const {
        if (level == 2) {
            using D = nanovdb::NanoUpper<float>::DataType;
            return upper + i * sizeof(D) + offsetof(D, mTable) + 8 * uint64_t(n);
        }
        using D = nanovdb::NanoLower<float>::DataType;
        return lower + i * sizeof(D) + offsetof(D, mTable) + 8 * uint64_t(n);
    }
    /// The first child slot of internal node i (level 2 or 1).
    uint32_t firstChild(int level, uint32_t i) const {
        const uint64_t maskAt = level == 2 ? upper + i * sizeof(nanovdb::NanoUpper<float>::DataType) +
                                                 offsetof(nanovdb::NanoUpper<float>::DataType, mChildMask)
                                           : lower + i * sizeof(nanovdb::NanoLower<float>::DataType) +
                                                 offsetof(nanovdb::NanoLower<float>::DataType, mChildMask);
        const uint32_t words = level == 2 ? 32768 / 64 : 4096 / 64;
        for (uint32_t w = 0; w < words; ++w) {
            const uint64_t m = get<uint64_t>(maskAt + 8 * w);
            if (m) return w * 64 + uint32_t(__builtin_ctzll(m));
        }
        return ~0u;
    }
};

/// Grids written by dmap convert: float, fp16 and fp8, read back as bytes.
const std::string& original(const std::string& enc) {
    static std::map<std::string, std::string> files;
    auto it = files.find(enc);
    if (it != files.end()) return it->second;
    TempDir t;
    writeText(t / "s.json", kBall);
    const auto r = runDmap("convert " + (t / "s.json") + " -o " + (t / "s.nvdb") + " --encoding " + enc + " --codec none");
    REQUIRE_MESSAGE(r.status == 0, r.output);
    return files[enc] = readText(t / "s.nvdb");
}

/// Writes `bytes` to a file, reads it, and returns the UserError's message ("" if it read).
std::string readError(const std::string& bytes) {
    TempDir t;
    const std::string p = t / "bad.nvdb";
    writeText(p, bytes);
    try {
        const auto grids = readNvdb(p);
        return grids.empty() ? "no grids" : "";
    } catch (const UserError& e) {
        const std::string m = e.what();
        CHECK_MESSAGE(m.find(p) == 0, m); // names the file first
        return m;
    }
}

struct Damage {
    const char* what;
    std::function<void(NvdbBytes&)> apply;
    const char* expected; ///< in the message
};

} // namespace

TEST_CASE("dmap's own .nvdb files pass the validator, with their checksums") {
    for (const std::string enc : {"float", "fp16", "fp8"}) {
        CAPTURE(enc);
        CHECK(readError(original(enc)) == "");
        NvdbBytes f(original(enc));
        CHECK(f.leafCount > 0);
        CHECK(f.get<uint64_t>(offsetof(nanovdb::GridData, mChecksum)) != ~uint64_t(0)); // the file carries one
    }
}

TEST_CASE("every field of a damaged .nvdb is refused with the file, the problem and the byte") {
    using GD = nanovdb::GridData;
    const uint64_t treeAt = sizeof(GD);
    const std::vector<Damage> damages = {
        {"file magic", [](NvdbBytes& f) { f.putFile<uint64_t>(0, 0x1234); }, "not a NanoVDB file"},
        {"file version", [](NvdbBytes& f) { f.putFile<uint32_t>(8, uint32_t(31) << 21); }, "NanoVDB file version 31.0"},
        {"codec", [](NvdbBytes& f) { f.putFile<uint16_t>(14, 7); }, "codec 7 (valid: 0 none, 1 zip, 2 blosc)"},
        {"grid count 0", [](NvdbBytes& f) { f.putFile<uint16_t>(12, 0); }, "a segment of no grids"},
        {"huge grid size", [](NvdbBytes& f) {
             f.putFile<uint64_t>(16, 0x700000000000000ull);
             f.putFile<uint64_t>(24, 0x700000000000000ull);
         }, "the file ends after"},
        {"grid size off", [](NvdbBytes& f) { f.putFile<uint64_t>(24, f.get<uint64_t>(offsetof(GD, mGridSize)) + 32); },
         "stored in"},
        {"name size", [](NvdbBytes& f) { f.putFile<uint32_t>(16 + offsetof(nanovdb::io::MetaData, nameSize), 0xffffff00u); },
         "grid name of"},
        {"truncated", [](NvdbBytes& f) { f.bytes.resize(f.bytes.size() / 2); }, "the file ends after"},
        {"trailing bytes", [](NvdbBytes& f) { f.bytes += "12345"; }, "segment header"},
        {"grid magic", [](NvdbBytes& f) { f.put<uint64_t>(0, 42); }, "no NanoVDB magic number"},
        {"grid version", [](NvdbBytes& f) { f.put<uint32_t>(offsetof(GD, mVersion), uint32_t(33) << 21); }, "NanoVDB version 33.0"},
        {"grid size field", [](NvdbBytes& f) { f.put<uint64_t>(offsetof(GD, mGridSize), 1ull << 40); }, "the grid says it holds"},
        {"grid index", [](NvdbBytes& f) { f.put<uint32_t>(offsetof(GD, mGridIndex), 3); }, "grid index 3 of 1"},
        {"grid name unterminated", [](NvdbBytes& f) { std::memset(&f.bytes[f.grid + offsetof(GD, mGridName)], 'a', 256); },
         "the grid name has no end"},
        {"long name flag", [](NvdbBytes& f) { f.put<uint32_t>(offsetof(GD, mFlags), f.get<uint32_t>(offsetof(GD, mFlags)) | 1u); },
         "blind data"},
        {"grid class", [](NvdbBytes& f) { f.put<uint32_t>(offsetof(GD, mGridClass), 99); }, "unknown grid class 99"},
        {"grid type out of range", [](NvdbBytes& f) { f.put<uint32_t>(offsetof(GD, mGridType), 1000); }, "value type code 1000"},
        {"grid type vec3f", [](NvdbBytes& f) { f.put<uint32_t>(offsetof(GD, mGridType), uint32_t(nanovdb::GridType::Vec3f)); },
         "value type Vec3f"},
        {"map NaN", [](NvdbBytes& f) { f.put<double>(offsetof(GD, mMap) + offsetof(nanovdb::Map, mMatD), std::nan("")); },
         "map is not finite"},
        {"map singular", [](NvdbBytes& f) {
             for (int k = 0; k < 9; ++k) f.put<double>(offsetof(GD, mMap) + offsetof(nanovdb::Map, mMatD) + 8 * k, 0.0);
         }, "map is singular"},
        {"voxel size", [](NvdbBytes& f) { f.put<double>(offsetof(GD, mVoxelSize), 0.0); }, "voxel size 0"},
        {"root offset misaligned", [=](NvdbBytes& f) { f.put<uint64_t>(treeAt + 24, f.get<uint64_t>(treeAt + 24) + 8); },
         "root offset"},
        {"root offset huge", [=](NvdbBytes& f) { f.put<uint64_t>(treeAt + 24, ~uint64_t(0) - 31); }, "root offset"},
        {"root table size", [](NvdbBytes& f) { f.put<uint32_t>(f.root + 24, 0xFFFFFFFFu); }, "the root's table of 4294967295 tiles"},
        {"leaf offset huge", [=](NvdbBytes& f) { f.put<uint64_t>(treeAt + 0, 1ull << 50); }, "leaf node offset"},
        {"leaf offset misaligned", [=](NvdbBytes& f) { f.put<uint64_t>(treeAt + 0, f.get<uint64_t>(treeAt) + 4); }, "leaf node offset"},
        {"lower offset into the root", [=](NvdbBytes& f) { f.put<uint64_t>(treeAt + 8, f.root - treeAt); }, "inside the nodes before them"},
        {"leaf count huge", [=](NvdbBytes& f) { f.put<uint32_t>(treeAt + 32, 0x7FFFFFFFu); }, "leaf nodes"},
        {"leaf count one less", [=](NvdbBytes& f) { f.put<uint32_t>(treeAt + 32, f.leafCount - 1); }, "outside the"},
        {"upper count one more", [=](NvdbBytes& f) { f.put<uint32_t>(treeAt + 40, f.upperCount + 1); }, ""},
        {"root tile child offset +32", [](NvdbBytes& f) {
             for (uint32_t t = 0;; ++t) {
                 const uint64_t at = f.tiles + 32 * t + 8;
                 if (f.get<int64_t>(at) != 0) { f.put<int64_t>(at, f.get<int64_t>(at) + 32); return; }
             }
         }, "points inside a upper node"},
        {"root tile child offset huge", [](NvdbBytes& f) { f.put<int64_t>(f.tiles + 8, int64_t(1) << 61); }, "points outside"},
        {"root tile child offset negative", [](NvdbBytes& f) { f.put<int64_t>(f.tiles + 8, std::numeric_limits<int64_t>::min()); },
         "points outside"},
        {"root tile key", [](NvdbBytes& f) { f.put<uint64_t>(f.tiles, f.get<uint64_t>(f.tiles) ^ (uint64_t(1) << 19)); },
         "lies outside the index range"},
        {"root tile key bit 63", [](NvdbBytes& f) { f.put<uint64_t>(f.tiles, f.get<uint64_t>(f.tiles) | (uint64_t(1) << 63)); },
         "key outside the coordinate range"},
        {"root tile key moved", [](NvdbBytes& f) { f.put<uint64_t>(f.tiles, f.get<uint64_t>(f.tiles) ^ 1u); }, "in a slot of origin"},
        {"upper child offset", [](NvdbBytes& f) {
             const uint32_t n = f.firstChild(2, 0);
             f.put<int64_t>(f.slot(2, 0, n), f.get<int64_t>(f.slot(2, 0, n)) + 64);
         }, "points inside a lower node"},
        {"upper child mask bit without a child", [](NvdbBytes& f) {
             using D = nanovdb::NanoUpper<float>::DataType;
             const uint64_t maskAt = f.upper + offsetof(D, mChildMask);
             // a slot without a child gets the child bit: its table entry (a value) is no child offset
             for (uint32_t n = 0; n < 32768; ++n) {
                 const uint64_t w = f.get<uint64_t>(maskAt + 8 * (n / 64));
                 if (!((w >> (n % 64)) & 1)) { f.put<uint64_t>(maskAt + 8 * (n / 64), w | (uint64_t(1) << (n % 64))); return; }
             }
         }, "child offset"},
        {"lower child twice", [](NvdbBytes& f) {
             const uint32_t n = f.firstChild(1, 0);
             // slot n's child offset copied to a second child slot of the same node, pointing at the same leaf
             using D = nanovdb::NanoLower<float>::DataType;
             const uint64_t maskAt = f.lower + offsetof(D, mChildMask);
             for (uint32_t m = n + 1; m < 4096; ++m) {
                 const uint64_t w = f.get<uint64_t>(maskAt + 8 * (m / 64));
                 if ((w >> (m % 64)) & 1) { f.put<int64_t>(f.slot(1, 0, m), f.get<int64_t>(f.slot(1, 0, n))); return; }
             }
         }, "the child of two slots"},
        {"leaf origin", [](NvdbBytes& f) { f.put<int32_t>(f.leaf, f.get<int32_t>(f.leaf) + 8); }, "in a slot of origin"},
        {"leaf origin INT_MAX", [](NvdbBytes& f) { f.put<int32_t>(f.leaf, std::numeric_limits<int32_t>::max()); }, "in a slot of origin"},
        {"leaf bbox", [](NvdbBytes& f) { f.put<uint8_t>(f.leaf + 12, 200); }, "bounding box past its extent"},
        {"lower origin", [](NvdbBytes& f) { f.put<int32_t>(f.lower + 4, f.get<int32_t>(f.lower + 4) + 128); }, "in a slot of origin"},
        {"leaf value", [](NvdbBytes& f) {
             if (f.type == nanovdb::GridType::Float) {
                 f.put<float>(f.leaf + offsetof(nanovdb::NanoLeaf<float>::DataType, mValues) + 40, std::nanf(""));
             } else {
                 f.put<float>(f.leaf + 84, INFINITY); // LeafFnBase::mQuantum: after origin, box, flags, mask, minimum
             }
         }, "non-finite"},
        {"background (no checksum)", [](NvdbBytes& f) {
             f.put<uint64_t>(offsetof(GD, mChecksum), ~uint64_t(0));
             f.put<float>(f.root + 28, INFINITY);
         }, "stores the non-finite"},
        {"background (checksum)", [](NvdbBytes& f) { f.put<float>(f.root + 28, INFINITY); }, "checksum does not match"},
        {"checksum", [](NvdbBytes& f) { f.bytes[f.grid + offsetof(GD, mGridName) + 1] ^= 1; }, "checksum does not match"},
        {"checksum of the root", [](NvdbBytes& f) { f.put<float>(f.root + 32, f.get<float>(f.root + 32) + 1.0f); },
         "checksum does not match"},
    };
    for (const std::string enc : {"float", "fp16", "fp8"}) {
        for (const auto& d : damages) {
            CAPTURE(enc);
            const std::string what = d.what;
            CAPTURE(what);
            NvdbBytes f(original(enc));
            d.apply(f);
            const std::string m = readError(f.bytes);
            CHECK_MESSAGE(!m.empty(), "accepted");
            CHECK_MESSAGE(m.find(d.expected) != std::string::npos, m);
            if (m.find("damaged NanoVDB file") != std::string::npos) CHECK_MESSAGE(m.find("at byte ") != std::string::npos, m);
        }
    }
}

TEST_CASE("a damaged .nvdb exits 1 from info and render, never 2 or a signal") {
    TempDir t;
    NvdbBytes f(original("fp8"));
    f.put<uint32_t>(f.root + 24, 0xFFFFFFFFu);
    writeText(t / "a.nvdb", f.bytes);
    NvdbBytes g(original("float"));
    g.put<int64_t>(g.tiles + 8, int64_t(1) << 40);
    writeText(t / "b.nvdb", g.bytes);
    for (const std::string& cmd : std::vector<std::string>{"info " + (t / "a.nvdb"), "render " + (t / "a.nvdb") + " -o " + (t / "a.exr") + " --res 32x32",
                                  "info " + (t / "b.nvdb") + " --json",
                                  "render " + (t / "b.nvdb") + " -o " + (t / "b.exr") + " --res 32x32"}) {
        CAPTURE(cmd);
        const auto r = runDmap(cmd);
        CHECK(r.status == 1);
        CHECK(r.output.find("damaged NanoVDB file") != std::string::npos);
        CHECK(r.output.find(".nvdb") != std::string::npos);
    }
    CHECK(!std::filesystem::exists(t / "a.exr"));
}

TEST_CASE("compressed .nvdb: zip and blosc give back every byte, NanoVDB reads them, damage is refused") {
    for (const std::string enc : {"float", "fp8"}) {
        // The grid as dmap wrote it uncompressed: the reference bytes.
        const NvdbBytes plain(original(enc));
        TempDir t;
        const auto grids = readNvdb([&] {
            writeText(t / "plain.nvdb", plain.bytes);
            return t / "plain.nvdb";
        }());
        REQUIRE(grids.size() == 1);
        for (const NvdbCodec codec : {NvdbCodec::Zip, NvdbCodec::Blosc}) {
            CAPTURE(enc);
            CAPTURE(toString(codec));
            const std::string p = t / (std::string(toString(codec)) + ".nvdb");
            const uint64_t bytes = writeNvdb(p, grids, codec);
            CHECK(bytes == std::filesystem::file_size(p));
            CHECK(bytes < plain.bytes.size() / 2); // a narrow band compresses
            const auto back = readNvdb(p);
            REQUIRE(back.size() == 1);
            REQUIRE(back[0].size() == grids[0].size());
            CHECK(std::memcmp(back[0].data(), grids[0].data(), grids[0].size()) == 0);
            // NanoVDB's own reader (built with both codecs) decompresses dmap's stream.
            const auto theirs = nanovdb::io::readGrids(p);
            REQUIRE(theirs.size() == 1);
            REQUIRE(theirs[0].size() == grids[0].size());
            CHECK(std::memcmp(theirs[0].data(), grids[0].data(), grids[0].size()) == 0);

            // Damage: the payload cut short, a flipped byte inside the stream, and a
            // stored size larger than the grid's record: refused, never a crash.
            const std::string file = readText(p);
            nanovdb::io::MetaData m;
            std::memcpy(&m, file.data() + sizeof(nanovdb::io::Header), sizeof m);
            const size_t payload = sizeof(nanovdb::io::Header) + sizeof m + m.nameSize;
            CHECK(readError(file.substr(0, file.size() - 7)).find("damaged NanoVDB file") != std::string::npos);
            // A flipped byte in the compressed data: zlib's Adler-32 catches it; Blosc
            // carries no checksum of its own, so the read may succeed with other
            // values (NanoVDB's partial checksum covers the headers only). Never a crash.
            std::string flipped = file;
            flipped[payload + 8 + (file.size() - payload - 8) / 2] ^= 0x5a;
            const std::string fe = readError(flipped);
            if (codec == NvdbCodec::Zip) CHECK_MESSAGE(fe.find("damaged NanoVDB file") != std::string::npos, fe);
            else CHECK_MESSAGE((fe.empty() || fe.find("damaged NanoVDB file") != std::string::npos), fe);
            // A damaged Blosc header (its stored sizes) is refused.
            if (codec == NvdbCodec::Blosc) {
                std::string head = file;
                for (size_t b = 4; b < 16; ++b) head[payload + 8 + b] = char(0xff);
                const std::string he = readError(head);
                CHECK_MESSAGE(he.find("damaged NanoVDB file") != std::string::npos, he);
            }
            std::string big = file;
            const uint64_t huge = uint64_t(1) << 40;
            std::memcpy(&big[payload], &huge, sizeof huge);
            const std::string be = readError(big);
            CHECK_MESSAGE(be.find("bytes in a grid stored in") != std::string::npos, be);
        }
    }
    CHECK_THROWS_WITH_AS(parseNvdbCodec("lz4"), doctest::Contains("valid: none, zip, blosc"), UserError);
}
