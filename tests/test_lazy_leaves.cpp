// Lazily decoded leaves (core/grid/lazy_leaves.h): the direct .vdb reader's signs,
// origins and leaf nodes against its eager read, the completed grid byte for byte,
// and renders from a lazy grid whose own leaf array is poisoned with NaN (so any
// read the marcher made there would show) against renders of the eager grid.
#include "core/levelset/narrowband.h"
#include "core/analytic/shapes.h"
#include "render/renderer.h"
#include "vdbio/vdb_direct.h"
#include "vdbio/vdb_file.h"

#include <doctest/doctest.h>
#include <openvdb/io/File.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <unistd.h>

using namespace dmap;
namespace fs = std::filesystem;

namespace {

using Leaf = nanovdb::NanoLeaf<float>;

struct TmpFile {
    fs::path path;
    explicit TmpFile(const std::string& name) {
        path = fs::temp_directory_path() / ("dmap_lazy_" + std::to_string(::getpid()) + "_" + name);
    }
    ~TmpFile() {
        std::error_code ec;
        fs::remove(path, ec);
    }
};

/// A sphere of radius r voxels, and a few tiles of both signs, written with
/// compression c (OpenVDB drops zip for level sets: levelSet false keeps it).
void writeSphere(const fs::path& p, double r, uint32_t compression, bool levelSet = true) {
    initVdb();
    auto g = sampleNarrowBand(AnalyticSdf(Sphere{Vec3d(0.3, -0.2, 0.1), r}), 1.0, 3.0);
    g->setName("ball");
    if (!levelSet) g->setGridClass(openvdb::GRID_UNKNOWN);
    g->tree().addTile(1, openvdb::Coord(4000, 0, 0), -0.5f, true); // a leaf-sized tile near zero
    openvdb::io::File f(p.string());
    f.setCompression(compression);
    f.write({g});
    f.close();
}

const Leaf* leaves(const NanoHandle& h) { return h.grid<float>()->tree().getFirstLeaf(); }
size_t leafCount(const NanoHandle& h) { return h.grid<float>()->tree().nodeCount(0); }

/// The lazy grid's own leaf array set to NaN bytes: nothing may read it.
void poison(NanoHandle& h) {
    std::memset(static_cast<void*>(const_cast<Leaf*>(leaves(h))), 0xFF, leafCount(h) * sizeof(Leaf));
}

bool allFinite(const RenderImage& im) {
    for (const auto* v : {&im.rgba, &im.depth, &im.normal, &im.irregular})
        for (float x : *v)
            if (!std::isfinite(x)) return false;
    return true;
}

} // namespace

TEST_CASE("lazy leaves: signs, origins and decoded nodes equal the eager read; the completed grid is byte-identical") {
    using namespace openvdb::io;
    // Every compression (zip is kept only for a grid that is not a level set).
    for (uint32_t c : {uint32_t(COMPRESS_ACTIVE_MASK), uint32_t(COMPRESS_NONE), uint32_t(COMPRESS_ZIP | COMPRESS_ACTIVE_MASK),
                       uint32_t(COMPRESS_BLOSC)}) {
        CAPTURE(c);
        TmpFile f("signs.vdb");
        writeSphere(f.path, 25.0, c, !(c & COMPRESS_ZIP));
        const auto eager = readVdbDirect(f.path);
        auto lazyRead = readVdbDirect(f.path, true, true);
        REQUIRE(eager.has_value());
        REQUIRE(lazyRead.has_value());
        const NanoHandle& e = *eager->front().nano;
        NanoHandle& l = *lazyRead->front().nano;
        CHECK(eager->front().lazy == nullptr);
        const auto lazy = lazyRead->front().lazy;
        REQUIRE(lazy != nullptr);
        const size_t n = leafCount(e);
        REQUIRE(n > 100);
        REQUIRE(lazy->count() == n);
        CHECK(lazy->decodedCount() == 0);
        REQUIRE(e.size() == l.size());
        // Everything above the leaves is written already.
        const size_t leafOffset = size_t(reinterpret_cast<const uint8_t*>(leaves(e)) - e.data());
        CHECK(std::memcmp(e.data(), l.data(), leafOffset) == 0);
        size_t badSigns = 0, badOrigins = 0, negatives = 0;
        for (size_t i = 0; i < n; ++i) {
            const Leaf& leaf = leaves(e)[i];
            for (uint32_t v = 0; v < 512; ++v) {
                const bool neg = leaf.getValue(v) < 0.0f;
                negatives += neg;
                badSigns += neg != bool((lazy->signs(i)[v >> 6] >> (v & 63)) & 1u);
            }
            const auto o = lazy->origin(i);
            badOrigins += nanovdb::Coord(o[0], o[1], o[2]) != leaf.origin();
        }
        CHECK(badSigns == 0);
        CHECK(badOrigins == 0);
        CHECK(negatives > 512); // the test sees both signs
        // Decoded leaves land in the arena in decode order, each node the eager one's bytes.
        poison(l);
        size_t badNodes = 0, decoded = 0;
        for (size_t i = n; i-- > 0;)
            if (i % 3 == 0) {
                lazy->decode(i);
                lazy->decode(i); // idempotent
                ++decoded;
                badNodes += std::memcmp(lazy->node(i), &leaves(e)[i], sizeof(Leaf)) != 0;
                badNodes += lazy->node(i) == &leaves(l)[i]; // not in the grid's own array
            }
        CHECK(badNodes == 0);
        CHECK(lazy->decodedCount() == decoded);
        CHECK(lazy->arenaBytes() == decoded * sizeof(Leaf));
        lazy->completeGrid();
        CHECK(lazy->decodedCount() == n);
        CHECK(std::memcmp(e.data(), l.data(), e.size()) == 0);
        for (size_t i = 0; i < n; i += 7) CHECK(lazy->node(i) == &leaves(l)[i]);
    }
}

TEST_CASE("lazy leaves: renders equal the eager grid's, with the grid's own leaf array poisoned, for 1 and 2 threads") {
    TmpFile f("render.vdb");
    writeSphere(f.path, 40.0, openvdb::io::COMPRESS_ACTIVE_MASK);
    struct View {
        Vec3d eye, at;
        int samples;
        double opacity;
    };
    const View views[] = {
        {Vec3d(30, 40, 90), Vec3d(0), 1, 1.0},    // one opaque object, rays in groups
        {Vec3d(-70, 10, 20), Vec3d(0), 4, 1.0},   // supersampled, one ray at a time
        {Vec3d(50, -60, 30), Vec3d(0), 1, 0.5},   // transparent: through the sphere and out
        {Vec3d(0.3, -0.2, 0.1), Vec3d(1, 2, 3), 1, 1.0}, // the camera inside
        {Vec3d(45, 0.2, 0.1), Vec3d(41, 0.2, 0.1), 1, 1.0}, // close up: a few leaves
    };
    for (size_t v = 0; v < std::size(views); ++v) {
        CAPTURE(v);
        CameraSpec cs;
        cs.eye = views[v].eye;
        cs.lookAt = views[v].at;
        cs.fovDeg = v == 3 ? 100.0 : 40.0;
        const Camera cam = makeCamera(cs, 72, 56, BBoxd());
        SceneObject so;
        so.name = "ball";
        so.material.opacity = views[v].opacity;
        RenderSettings s;
        s.samples = views[v].samples;
        s.aov.depth = s.aov.normal = s.aov.irregular = true;
        auto eagerRead = readVdbDirect(f.path);
        REQUIRE(eagerRead.has_value());
        std::vector<RenderObject> eager;
        eager.push_back(prepareObject(std::move(*eagerRead->front().nano), so));
        const RenderResult want = render(eager, cam, s);
        REQUIRE(allFinite(want.image));
        CHECK(want.stats.objects[0].hits > 100);
        for (int threads : {1, 2}) {
            CAPTURE(threads);
            auto lazyRead = readVdbDirect(f.path, true, true); // fresh: nothing decoded yet
            REQUIRE(lazyRead.has_value());
            NanoHandle h = std::move(*lazyRead->front().nano);
            const auto lazy = lazyRead->front().lazy;
            REQUIRE(lazy != nullptr);
            poison(h);
            std::vector<RenderObject> objs;
            objs.push_back(prepareObject(std::move(h), so, lazy));
            REQUIRE(objs[0].lazyLeaves == lazy);
            RenderResult got;
            {
                tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
                got = render(objs, cam, s);
            }
            CHECK(got.stats.objects[0].hits == want.stats.objects[0].hits);
            CHECK(got.image.rgba == want.image.rgba);
            CHECK(got.image.depth == want.image.depth);
            CHECK(got.image.normal == want.image.normal);
            CHECK(got.image.irregular == want.image.irregular);
            // Only what the rays reached was decoded (a third of a sphere seen from outside).
            CHECK(lazy->decodedCount() > 0);
            if (v == 0) CHECK(lazy->decodedCount() < lazy->count() / 2);
            if (v == 4) CHECK(lazy->decodedCount() < lazy->count() / 10);
        }
    }
}

TEST_CASE("lazy leaves: an estimator that reads the whole grid completes it first") {
    TmpFile f("binary.vdb");
    writeSphere(f.path, 20.0, openvdb::io::COMPRESS_ACTIVE_MASK);
    auto eagerRead = readVdbDirect(f.path);
    auto lazyRead = readVdbDirect(f.path, true, true);
    REQUIRE(eagerRead.has_value());
    REQUIRE(lazyRead.has_value());
    SceneObject so;
    so.name = "ball";
    so.normals.kind = NormalsSpec::Kind::Binary;
    const auto lazy = lazyRead->front().lazy;
    NanoHandle h = std::move(*lazyRead->front().nano);
    poison(h); // completeGrid() overwrites it all
    std::vector<RenderObject> a, b;
    a.push_back(prepareObject(std::move(*eagerRead->front().nano), so));
    b.push_back(prepareObject(std::move(h), so, lazy));
    CHECK(b[0].lazyLeaves == nullptr);
    CHECK(lazy->decodedCount() == lazy->count());
    CHECK(std::memcmp(a[0].handle.data(), b[0].handle.data(), a[0].handle.size()) == 0);
    CameraSpec cs;
    cs.eye = Vec3d(30, 40, 60);
    cs.lookAt = Vec3d(0);
    cs.fovDeg = 40.0;
    const Camera cam = makeCamera(cs, 48, 40, BBoxd());
    RenderSettings s;
    const RenderResult ra = render(a, cam, s), rb = render(b, cam, s);
    CHECK(ra.stats.objects[0].hits > 100);
    CHECK(ra.image.rgba == rb.image.rgba);
}
