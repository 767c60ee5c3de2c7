// The direct .vdb -> NanoVDB reader against OpenVDB's reader + toNano: every
// compression, half storage, tiles at every level, several grids, linear maps;
// truncated files refused; unsupported layouts fall back (nullopt).
#include "cli_util.h"
#include "core/base/errors.h"
#include "core/levelset/nano.h"
#include "core/levelset/narrowband.h"
#include "core/analytic/shapes.h"
#include "vdbio/vdb_direct.h"
#include "vdbio/vdb_file.h"

#include <doctest/doctest.h>
#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>

#include <cstring>
#include <filesystem>
#include <set>
#include <sstream>
#include <fstream>
#include <unistd.h>

using namespace dmap;
namespace fs = std::filesystem;

namespace {

struct Dir {
    fs::path path;
    Dir() {
        static int n = 0;
        path = fs::temp_directory_path() / ("dmap_direct_" + std::to_string(::getpid()) + "_" + std::to_string(n++));
        fs::create_directories(path);
    }
    ~Dir() {
        std::error_code ec;
        fs::remove_all(path, ec);
    }
    fs::path operator/(const std::string& f) const { return path / f; }
};

bool sameBits(const void* a, const void* b, size_t n) { return std::memcmp(a, b, n) == 0; }

/// Field-by-field equality of two NanoVDB float grids (the union slots of
/// internal-node tiles are compared by what they hold: a value or a child offset;
/// toNano leaves the other 4 bytes of a value slot unset).
void checkSameNano(const NanoHandle& direct, const NanoHandle& ref) {
    const auto* a = direct.grid<float>();
    const auto* b = ref.grid<float>();
    REQUIRE(a != nullptr);
    REQUIRE(b != nullptr);
    const auto& ga = *a->data();
    const auto& gb = *b->data();
    CHECK(ga.mMagic == gb.mMagic);
    CHECK(ga.mChecksum == gb.mChecksum);
    CHECK(ga.mVersion.id() == gb.mVersion.id());
    CHECK(ga.mFlags == gb.mFlags);
    CHECK(ga.mGridSize == gb.mGridSize);
    CHECK(std::string(ga.mGridName) == std::string(gb.mGridName));
    CHECK(sameBits(&ga.mMap, &gb.mMap, sizeof(ga.mMap)));
    CHECK(sameBits(&ga.mWorldBBox, &gb.mWorldBBox, sizeof(ga.mWorldBBox)));
    CHECK(sameBits(&ga.mVoxelSize, &gb.mVoxelSize, sizeof(ga.mVoxelSize)));
    CHECK(ga.mGridClass == gb.mGridClass);
    CHECK(ga.mGridType == gb.mGridType);
    CHECK(ga.mBlindMetadataCount == gb.mBlindMetadataCount);
    REQUIRE(direct.size() == ref.size());
    // Tree: node offsets, node and tile counts, active voxel count (64 B, all set).
    CHECK(sameBits(a->tree().data(), b->tree().data(), sizeof(*a->tree().data())));
    // Root: zeroed then filled by both, so byte-identical with its tiles.
    const auto& ra = a->tree().root();
    const auto& rb = b->tree().root();
    REQUIRE(ra.tileCount() == rb.tileCount());
    CHECK(sameBits(ra.data(), rb.data(), nanovdb::NanoRoot<float>::memUsage(ra.tileCount())));
    auto checkNodes = [](const auto* na, const auto* nb, uint32_t count) {
        for (uint32_t i = 0; i < count; ++i) {
            const auto& da = *na[i].data();
            const auto& db = *nb[i].data();
            CHECK(sameBits(&da.mBBox, &db.mBBox, sizeof(da.mBBox)));
            CHECK(da.mFlags == db.mFlags);
            CHECK(sameBits(&da.mValueMask, &db.mValueMask, sizeof(da.mValueMask)));
            CHECK(sameBits(&da.mChildMask, &db.mChildMask, sizeof(da.mChildMask)));
            CHECK(sameBits(&da.mMinimum, &db.mMinimum, 16));
            uint32_t bad = 0;
            for (uint32_t n = 0; n < (1u << (3 * std::remove_reference_t<decltype(na[i])>::LOG2DIM)); ++n) {
                if (da.mChildMask.isOn(n)) bad += da.mTable[n].child != db.mTable[n].child;
                else bad += !sameBits(&da.mTable[n].value, &db.mTable[n].value, sizeof(float));
            }
            CHECK(bad == 0);
        }
    };
    const auto& ta = a->tree();
    const auto& tb = b->tree();
    checkNodes(ta.getFirstNode<2>(), tb.getFirstNode<2>(), ta.nodeCount(2));
    checkNodes(ta.getFirstNode<1>(), tb.getFirstNode<1>(), ta.nodeCount(1));
    // Leaves: bbox, flags, mask, statistics and all 512 values, byte for byte.
    CHECK(sameBits(ta.getFirstNode<0>(), tb.getFirstNode<0>(), size_t(ta.nodeCount(0)) * sizeof(nanovdb::NanoLeaf<float>)));
}

/// Reads `p` both ways and compares every grid; returns the number of float grids.
int checkFile(const fs::path& p) {
    const auto direct = readVdbDirect(p);
    REQUIRE(direct.has_value());
    const auto ref = readVdb(p);
    REQUIRE(direct->size() == ref.size());
    int floats = 0;
    for (size_t i = 0; i < ref.size(); ++i) {
        const auto& d = (*direct)[i];
        CAPTURE(d.name);
        CHECK(d.name == ref[i]->getName());
        CHECK(d.valueType == ref[i]->valueType());
        CHECK(d.gridClass == openvdb::GridBase::gridClassToString(ref[i]->getGridClass()));
        auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(ref[i]);
        CHECK(d.nano.has_value() == bool(fg));
        if (!fg || !d.nano) continue;
        ++floats;
        CHECK(d.uniformVoxels == fg->hasUniformVoxels());
        // Real answers from the OpenVDB tree, then the full structural comparison.
        const auto* g = d.nano->grid<float>();
        CHECK(g->activeVoxelCount() == fg->activeVoxelCount());
        const auto bb = fg->evalActiveVoxelBoundingBox();
        if (fg->activeVoxelCount() > 0) {
            CHECK(g->indexBBox().min() == nanovdb::Coord(bb.min()[0], bb.min()[1], bb.min()[2]));
            CHECK(g->indexBBox().max() == nanovdb::Coord(bb.max()[0], bb.max()[1], bb.max()[2]));
        }
        checkSameNano(*d.nano, toNano(*fg, Encoding::Float, NanoUse::Render));
    }
    return floats;
}

openvdb::FloatGrid::Ptr sphereGrid() {
    AnalyticSdf s(Sphere{Vec3d(0.3, -0.2, 0.1), 21.0});
    auto g = sampleNarrowBand(s, 1.0, 3.0);
    g->setName("ball");
    return g;
}

/// Tiles at the root, upper and lower levels and leaves with every kind of
/// inactive values (each active-mask compression case of io/Compression.h).
openvdb::FloatGrid::Ptr tiledGrid() {
    const float bg = 2.f;
    auto g = openvdb::FloatGrid::create(bg);
    g->setName("tiles");
    auto& t = g->tree();
    t.addTile(1, openvdb::Coord(0, 0, 0), 0.5f, true);        // leaf-sized active tile in a lower node
    t.addTile(1, openvdb::Coord(8, 0, 0), -7.f, false);       // inactive leaf-sized tile
    t.addTile(2, openvdb::Coord(256, 0, 0), 0.75f, true);     // lower-sized active tile in an upper node
    t.addTile(3, openvdb::Coord(8192, 0, 0), 1.f, true);      // active root tile
    t.addTile(3, openvdb::Coord(-4096, 0, 4096), 0.25f, false); // inactive, non-background root tile
    // Leaves along y; i = inactive pattern.
    for (int kind = 0; kind < 8; ++kind) {
        auto* leaf = t.touchLeaf(openvdb::Coord(16, 8 * kind, 0));
        for (openvdb::Index n = 0; n < 512; ++n) {
            const bool on = kind == 7 || (n % 3 == 0);
            float inactive = bg;
            switch (kind) {
            case 0: inactive = bg; break;                           // NO_MASK_OR_INACTIVE_VALS
            case 1: inactive = -bg; break;                          // NO_MASK_AND_MINUS_BG
            case 2: inactive = 0.3f; break;                         // NO_MASK_AND_ONE_INACTIVE_VAL
            case 3: inactive = (n & 1) ? bg : -bg; break;           // MASK_AND_NO_INACTIVE_VALS
            case 4: inactive = (n & 1) ? bg : 0.3f; break;          // MASK_AND_ONE_INACTIVE_VAL
            case 5: inactive = (n & 1) ? 0.6f : 0.3f; break;        // MASK_AND_TWO_INACTIVE_VALS
            case 6: inactive = float(n % 5) * 0.1f; break;          // NO_MASK_AND_ALL_VALS
            default: break;                                         // 7: all active
            }
            leaf->setValueOnly(n, on ? 0.01f * float(n) - 1.f : inactive);
            leaf->setActiveState(n, on);
        }
    }
    return g;
}

openvdb::Vec3fGrid::Ptr vectorGrid() {
    auto v = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.f));
    v->setName("velocity");
    v->tree().setValue(openvdb::Coord(1, 2, 3), openvdb::Vec3f(1.f, 2.f, 3.f));
    return v;
}

void writeFile(const fs::path& p, const openvdb::GridPtrVec& grids, uint32_t compression) {
    openvdb::io::File f(p.string());
    f.setCompression(compression);
    f.write(grids);
    f.close();
}

/// An io::Stream file (no grid offsets to shift) of `grid`, whose map must be a
/// UniformScaleMap, with that map replaced by map `type` serialized as `bytes`.
void writeWithMap(const fs::path& p, const openvdb::FloatGrid::Ptr& grid, const std::string& type, const std::string& bytes) {
    REQUIRE(grid->transform().mapType() == "UniformScaleMap");
    std::ostringstream os;
    openvdb::io::Stream(os).write(openvdb::GridPtrVec{grid});
    std::string file = os.str();
    auto prefixed = [](const std::string& s) {
        const uint32_t n = uint32_t(s.size());
        return std::string(reinterpret_cast<const char*>(&n), 4) + s;
    };
    const std::string from = prefixed("UniformScaleMap");
    const size_t at = file.find(from);
    REQUIRE(at != std::string::npos);
    file.replace(at, from.size() + 5 * 24, prefixed(type) + bytes); // its read(): scale, voxel size, 3 inverses
    std::ofstream(p, std::ios::binary) << file;
}

std::string readBytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

} // namespace

TEST_CASE("direct .vdb reader: every compression, half storage, tiles, several grids, bit-identical to OpenVDB + toNano") {
    initVdb();
    Dir d;
    auto ball = sphereGrid();
    auto tiles = tiledGrid();
    auto halfBall = openvdb::gridPtrCast<openvdb::FloatGrid>(ball->deepCopyGrid());
    halfBall->setName("ball_half");
    halfBall->setSaveFloatAsHalf(true);
    auto halfTiles = openvdb::gridPtrCast<openvdb::FloatGrid>(tiles->deepCopyGrid());
    halfTiles->setName("tiles_half");
    halfTiles->setSaveFloatAsHalf(true);
    auto fog = openvdb::gridPtrCast<openvdb::FloatGrid>(tiles->deepCopyGrid());
    fog->setName("fog");
    fog->setGridClass(openvdb::GRID_FOG_VOLUME);
    const openvdb::GridPtrVec grids{ball, vectorGrid(), tiles, halfBall, halfTiles, fog};
    using namespace openvdb::io;
    for (uint32_t c : {uint32_t(COMPRESS_NONE), uint32_t(COMPRESS_ZIP), uint32_t(COMPRESS_ACTIVE_MASK),
                       uint32_t(COMPRESS_BLOSC), uint32_t(COMPRESS_ZIP | COMPRESS_ACTIVE_MASK),
                       uint32_t(COMPRESS_BLOSC | COMPRESS_ACTIVE_MASK)}) {
        CAPTURE(c);
        const fs::path p = d / ("c" + std::to_string(c) + ".vdb");
        writeFile(p, grids, c);
        CHECK(checkFile(p) == 5);
    }
    // dmap's own writer (active mask), and io::Stream (no grid offsets).
    writeVdb(d / "dmap.vdb", {ball, halfTiles});
    CHECK(checkFile(d / "dmap.vdb") == 2);
    {
        std::ofstream os(d / "stream.vdb", std::ios::binary);
        openvdb::io::Stream(os).write(openvdb::GridPtrVec{tiles, ball});
    }
    CHECK(checkFile(d / "stream.vdb") == 2);
    // A vector grid in a stream file cannot be skipped without offsets: fallback.
    {
        std::ofstream os(d / "stream_vec.vdb", std::ios::binary);
        openvdb::io::Stream(os).write(openvdb::GridPtrVec{vectorGrid(), ball});
    }
    CHECK_FALSE(readVdbDirect(d / "stream_vec.vdb").has_value());
    // The tile grid really has tiles at every level (so the test covers them).
    const auto direct = readVdbDirect(d / "dmap.vdb");
    REQUIRE(direct.has_value());
    const auto* tg = (*direct)[1].nano->grid<float>();
    CHECK(tg->tree().data()->mTileCount[0] == 1);
    CHECK(tg->tree().data()->mTileCount[1] == 1);
    CHECK(tg->tree().data()->mTileCount[2] == 1);
    CHECK(tg->tree().nodeCount(0) == 8);
    // root tile 4096^3, upper-level tile 128^3, lower-level tile 8^3, 7 leaves with 171
    // active voxels (n % 3 == 0) and one full leaf.
    CHECK(tg->activeVoxelCount() == 4096ull * 4096 * 4096 + 128ull * 128 * 128 + 512 + 7 * 171 + 512);
}

TEST_CASE("direct .vdb reader: linear maps incl. an affine map and non-uniform scale; frustum falls back") {
    initVdb();
    Dir d;
    auto affine = sphereGrid();
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.preRotate(openvdb::math::X_AXIS, 0.3);
    m.preScale(openvdb::Vec3d(0.5));
    m.postTranslate(openvdb::Vec3d(1, 2, 3));
    affine->setTransform(openvdb::math::Transform::createLinearTransform(m));
    REQUIRE(affine->transform().mapType() == "AffineMap");
    auto scaled = sphereGrid();
    scaled->setName("scaled");
    scaled->setTransform(openvdb::math::Transform::Ptr(
        new openvdb::math::Transform(openvdb::math::MapBase::Ptr(new openvdb::math::ScaleMap(openvdb::Vec3d(1, 2, 3))))));
    auto shifted = sphereGrid(); // the Transform makes it a UniformScaleTranslateMap
    shifted->setName("shifted");
    shifted->setTransform(openvdb::math::Transform::Ptr(new openvdb::math::Transform(
        openvdb::math::MapBase::Ptr(new openvdb::math::TranslationMap(openvdb::Vec3d(-1, 0.5, 2))))));
    auto uniform = sphereGrid();
    uniform->setName("uniform");
    uniform->setTransform(openvdb::math::Transform::createLinearTransform(0.25));
    uniform->transform().postTranslate(openvdb::Vec3d(4, 5, 6));
    auto stretched = sphereGrid(); // non-uniform scale and a translation
    stretched->setName("stretched");
    stretched->setTransform(openvdb::math::Transform::Ptr(new openvdb::math::Transform(openvdb::math::MapBase::Ptr(
        new openvdb::math::ScaleTranslateMap(openvdb::Vec3d(0.5, 0.25, 2), openvdb::Vec3d(7, -8, 9))))));
    auto squashed = sphereGrid(); // an affine map with non-uniform scale
    squashed->setName("squashed");
    openvdb::math::Mat4d ms = m;
    ms.preScale(openvdb::Vec3d(1, 3, 1));
    squashed->setTransform(openvdb::math::Transform::createLinearTransform(ms));
    const openvdb::GridPtrVec grids{affine, scaled, shifted, uniform, stretched, squashed, sphereGrid()};
    writeVdb(d / "maps.vdb", grids);
    CHECK(checkFile(d / "maps.vdb") == 7); // matrix, voxel size, uniformVoxels against OpenVDB
    const auto r = readVdbDirect(d / "maps.vdb");
    REQUIRE(r.has_value());
    std::set<std::string> types;
    for (const auto& g : grids) types.insert(g->transform().mapType());
    CHECK(types == std::set<std::string>{"AffineMap", "ScaleMap", "ScaleTranslateMap", "UniformScaleMap", "UniformScaleTranslateMap"});
    // A Transform simplifies a TranslationMap or UnitaryMap to one of those, but
    // files may hold them: written into a stream file in place of the map.
    const openvdb::Vec3d t(-1, 0.5, 2);
    writeWithMap(d / "translation.vdb", sphereGrid(), "TranslationMap", std::string(reinterpret_cast<const char*>(t.asPointer()), 24));
    openvdb::math::Mat4d rot = openvdb::math::Mat4d::identity();
    rot.preRotate(openvdb::math::Y_AXIS, 0.7);
    writeWithMap(d / "unitary.vdb", sphereGrid(), "UnitaryMap", std::string(reinterpret_cast<const char*>(rot.asPointer()), 128));
    for (const char* type : {"TranslationMap", "UnitaryMap"}) {
        CAPTURE(type);
        const fs::path p = d / (std::string(type) == "UnitaryMap" ? "unitary.vdb" : "translation.vdb");
        REQUIRE(readVdb(p)[0]->transform().mapType() == type);
        CHECK(checkFile(p) == 1);
        CHECK(readVdbDirect(p)->front().uniformVoxels);
    }
    // A singular matrix, which OpenVDB's AffineMap refuses: declined.
    writeWithMap(d / "singular.vdb", sphereGrid(), "AffineMap", std::string(128, '\0'));
    CHECK_FALSE(readVdbDirect(d / "singular.vdb").has_value());
    CHECK((*r)[0].uniformVoxels);
    CHECK_FALSE((*r)[1].uniformVoxels);
    CHECK_FALSE((*r)[4].uniformVoxels);
    CHECK_FALSE((*r)[5].uniformVoxels);
    CHECK((*r)[0].nano->grid<float>()->voxelSize()[0] == doctest::Approx(0.5));

    auto frustum = sphereGrid();
    frustum->setTransform(openvdb::math::Transform::createFrustumTransform(
        openvdb::BBoxd(openvdb::Vec3d(0), openvdb::Vec3d(10)), 0.5, 2.0, 0.1));
    writeVdb(d / "frustum.vdb", {frustum});
    CHECK_FALSE(readVdbDirect(d / "frustum.vdb").has_value());
}

TEST_CASE("direct .vdb reader: grid types, grid classes and half floats as OpenVDB's library has them") {
    initVdb();
    // Every grid type openvdb::initialize() registers, and only those.
    std::set<std::string> registered;
    openvdb::GridTypes::foreach([&](auto grid) {
        using GridT = std::remove_pointer_t<decltype(grid)>;
        const std::string type = GridT::gridType();
        registered.insert(type);
        CAPTURE(type);
        REQUIRE(vdbformat::registeredValueType(type) != nullptr);
        CHECK(std::string(vdbformat::registeredValueType(type)) == openvdb::GridBase::createGrid(type)->valueType());
    });
    CHECK(registered.size() == 11);
    for (const char* t : {"Tree_float_5_4_3_HalfFloat", "Tree_float_6_5_4", "Tree_string_5_4_3", "", "Tree_vec3s_5_4_3 "}) {
        CAPTURE(t);
        CHECK(openvdb::GridBase::isRegistered(t) == (vdbformat::registeredValueType(t) != nullptr));
    }
    for (const char* c : {"level set", "Level Set", " fog volume\t", "STAGGERED", "unknown", "", "levelset", "level  set", "\n"}) {
        CAPTURE(c);
        CHECK(vdbformat::gridClassName(c) == openvdb::GridBase::gridClassToString(openvdb::GridBase::stringToGridClass(c)));
    }
    CHECK(openvdb::GridBase::gridClassToString(openvdb::GRID_LEVEL_SET) == kLevelSetClass);
    // Every half bit pattern (NaN payloads too) widens to the same float bits as in
    // libopenvdb's reader, which (built for the x86-64 baseline) takes Imath's lookup
    // table. openvdb::math::half is Imath::half, whose inline conversion in a file
    // built with F16C (DMAP_MARCH=x86-64-v3) is the instruction, which quiets
    // signalling NaNs: the table is the reference, and equals half there otherwise.
    int bad = 0, sameAsHalf = 0;
    for (uint32_t b = 0; b < 65536; ++b) {
        openvdb::math::half h;
        h.setBits(uint16_t(b));
        const float ref = imath_half_to_float_table[b].f, mine = vdbformat::halfToFloat(uint16_t(b)), viaHalf = float(h);
        bad += !sameBits(&ref, &mine, sizeof ref);
        sameAsHalf += sameBits(&ref, &viaHalf, sizeof ref);
    }
    CHECK(bad == 0);
#if defined(__F16C__)
    CHECK(sameAsHalf == 65536 - 2 * 511); // all but the signalling NaNs (511 payloads per sign)
#else
    CHECK(sameAsHalf == 65536);
#endif
}

TEST_CASE("direct .vdb reader: 1 and N threads give identical buffers") {
    initVdb();
    Dir d;
    writeFile(d / "t.vdb", {sphereGrid(), tiledGrid()}, openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK);
    const auto one = readVdbDirect(d / "t.vdb", false);
    const auto many = readVdbDirect(d / "t.vdb", true);
    REQUIRE(one.has_value());
    REQUIRE(many.has_value());
    REQUIRE(one->size() == 2);
    for (size_t i = 0; i < 2; ++i) {
        const auto& a = *(*one)[i].nano;
        const auto& b = *(*many)[i].nano;
        REQUIRE(a.size() == b.size());
        CHECK(std::memcmp(a.data(), b.data(), a.size()) == 0);
    }
}

TEST_CASE("direct .vdb reader: truncated files are refused with the path named, never read past the end") {
    initVdb();
    Dir d;
    for (uint32_t c : {uint32_t(openvdb::io::COMPRESS_ACTIVE_MASK), uint32_t(openvdb::io::COMPRESS_BLOSC)}) {
        const fs::path p = d / "full.vdb";
        writeFile(p, {vectorGrid(), sphereGrid()}, c);
        const std::string full = readBytes(p);
        for (size_t cut : {size_t(5), size_t(60), size_t(200), full.size() / 4, full.size() / 2, full.size() - 100,
                           full.size() - 1}) {
            CAPTURE(cut);
            const fs::path q = d / "cut.vdb";
            std::ofstream(q, std::ios::binary) << full.substr(0, cut);
            CHECK_THROWS_WITH_AS(readVdbDirect(q), doctest::Contains("cut.vdb"), UserError);
        }
    }
    CHECK_THROWS_AS(readVdbDirect(d / "missing.vdb"), UserError);
}

TEST_CASE("direct .vdb reader: other file versions, instanced grids and long names fall back; damage is refused") {
    initVdb();
    Dir d;
    writeFile(d / "v.vdb", {sphereGrid()}, openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK);
    std::string bytes = readBytes(d / "v.vdb");
    REQUIRE(readVdbDirect(d / "v.vdb").has_value());
    // File format version (uint32 after the 8-byte magic): 223 is older than what OpenVDB 10 writes.
    std::string older = bytes;
    const uint32_t v223 = 223;
    std::memcpy(&older[8], &v223, 4);
    std::ofstream(d / "old.vdb", std::ios::binary) << older;
    CHECK_FALSE(readVdbDirect(d / "old.vdb").has_value());
    // Not a VDB file at all: readVdb gives the message.
    std::ofstream(d / "text.vdb", std::ios::binary) << "this is not a VDB file at all";
    CHECK_FALSE(readVdbDirect(d / "text.vdb").has_value());
    // Two grids sharing one tree: io::File writes the second as an instance.
    auto a = sphereGrid();
    auto b = openvdb::gridPtrCast<openvdb::FloatGrid>(a->copyGrid());
    b->setName("instance");
    writeFile(d / "inst.vdb", {a, b}, openvdb::io::COMPRESS_ACTIVE_MASK);
    CHECK_FALSE(readVdbDirect(d / "inst.vdb").has_value());
    // A 300-character name needs NanoVDB blind data: fallback.
    auto longName = sphereGrid();
    longName->setName(std::string(300, 'n'));
    writeVdb(d / "long.vdb", {longName});
    CHECK_FALSE(readVdbDirect(d / "long.vdb").has_value());
    // Damage (bytes overwritten inside the leaf data): UserError naming the file or,
    // where it lands in raw (uncompressible, stored) values, OpenVDB's reading; never a crash.
    int refused = 0;
    for (size_t at : {bytes.size() / 3, bytes.size() / 2, bytes.size() * 3 / 4}) {
        CAPTURE(at);
        std::string bad = bytes;
        for (size_t i = at; i < at + 64 && i < bad.size(); ++i) bad[i] = char(0xA5);
        std::ofstream(d / "bad.vdb", std::ios::binary) << bad;
        bool threw = false;
        try {
            (void)readVdbDirect(d / "bad.vdb");
        } catch (const UserError& e) {
            CHECK(std::string(e.what()).find("bad.vdb") != std::string::npos);
            threw = true;
            ++refused;
        }
        // Damage the format cannot detect (raw chunks have no checksum) must read as
        // OpenVDB reads it: the same grid, voxel for voxel.
        if (!threw) CHECK(checkFile(d / "bad.vdb") == 1);
    }
    CHECK(refused >= 1); // at least the overwrite inside a compressed chunk is refused
}

TEST_CASE("dmap render reads float .vdb files directly (to_nano 0), fp8 through OpenVDB; the same image either way") {
    initVdb();
    Dir d;
    writeFile(d / "s.vdb", {vectorGrid(), sphereGrid()}, openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
    const std::string view = " --eye 0,0,60 --look-at 0,0,0 --res 40x30 --quiet";
    const std::string s = (d / "s.vdb").string();
    const auto direct = dmap::test::runDmap("render " + s + " -o " + (d / "a.exr").string() + " --png " +
                                            (d / "a.png").string() + view + " --report " + (d / "a.json").string());
    REQUIRE(direct.status == 0);
    const auto rep = dmap::test::readJson((d / "a.json").string());
    CHECK(rep["stages"]["to_nano"].get<double>() == 0.0);
    CHECK(rep["stages"]["read"].get<double>() > 0.0);
    const auto fp8 = dmap::test::runDmap("render " + s + " -o " + (d / "b.exr").string() + view + " --encoding fp8 --report " +
                                         (d / "b.json").string());
    REQUIRE(fp8.status == 0);
    CHECK(dmap::test::readJson((d / "b.json").string())["stages"]["to_nano"].get<double>() > 0.0);
    // The OpenVDB path for the same float grid: a file the direct reader leaves to it
    // (an io::Stream file with a vector grid first) gives the identical image.
    {
        std::ofstream os(d / "t.vdb", std::ios::binary);
        openvdb::io::Stream(os).write(openvdb::GridPtrVec{vectorGrid(), sphereGrid()});
    }
    REQUIRE_FALSE(readVdbDirect(d / "t.vdb").has_value());
    const auto viaOpenVdb = dmap::test::runDmap("render " + (d / "t.vdb").string() + " -o " + (d / "c.exr").string() + " --png " +
                                                (d / "c.png").string() + view);
    REQUIRE(viaOpenVdb.status == 0);
    CHECK(readBytes(d / "a.png") == readBytes(d / "c.png"));
    // A truncated file: exit 1 naming it, no output written.
    const std::string full = readBytes(d / "s.vdb");
    std::ofstream(d / "cut.vdb", std::ios::binary) << full.substr(0, full.size() / 2);
    const auto cut = dmap::test::runDmap("render " + (d / "cut.vdb").string() + " -o " + (d / "cut.exr").string() + view);
    CHECK(cut.status == 1);
    CHECK(cut.output.find("cut.vdb") != std::string::npos);
    CHECK_FALSE(fs::exists(d / "cut.exr"));
}
