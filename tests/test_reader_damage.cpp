// Damaged or hostile inputs of every reader other than .nvdb (test_nvdb_damage.cpp):
// each exits 1 with a message naming the file and the problem, never 2, a signal
// or a hang. Each case is one the readers once crashed on, hung on or accepted.
#include "cli_util.h"

#include <doctest/doctest.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstring>
#include <sys/stat.h>

using namespace dmap::test;

namespace {

/// Runs dmap under a time limit (a hang fails the test instead of stopping the suite).
RunResult runLimited(const std::string& args) { return runProgram("timeout 60 " + std::string(DMAP_EXE), args); }

void expectRefused(const std::string& args, const std::string& file, const std::string& expect) {
    CAPTURE(args);
    const auto r = runLimited(args);
    CHECK_MESSAGE(r.status == 1, r.output);
    CHECK_MESSAGE(r.output.find(file) != std::string::npos, r.output);
    CHECK_MESSAGE(r.output.find(expect) != std::string::npos, r.output);
}

std::string bytesOf(const void* p, size_t n) { return std::string(static_cast<const char*>(p), n); }

void writeGrid(const std::string& path, openvdb::FloatGrid::Ptr g, uint32_t compression) {
    openvdb::io::File f(path);
    f.setCompression(compression);
    f.write({g});
    f.close();
}

} // namespace

TEST_CASE(".vdb: chunk sizes, root tables and origins OpenVDB's reader trusts are refused first") {
    openvdb::initialize();
    TempDir t;
    // A Blosc leaf chunk whose size says "-100000 raw bytes" (OpenVDB reads them into 2 KB).
    {
        auto g = openvdb::FloatGrid::create(3.0f);
        g->setName("s");
        auto acc = g->getAccessor();
        for (int i = 0; i < 512; ++i) acc.setValue(openvdb::Coord(i >> 6, (i >> 3) & 7, i & 7), std::sin(float(i) * 7.1f));
        writeGrid(t / "blosc.vdb", g, openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
        std::string b = readText(t / "blosc.vdb");
        size_t found = 0;
        for (size_t i = 0; i + 16 <= b.size(); ++i) {
            int64_t n;
            uint32_t nbytes;
            std::memcpy(&n, &b[i], 8);
            std::memcpy(&nbytes, &b[i + 12], 4);
            if (n > 16 && n <= 4096 && b[i + 8] == 2 && b[i + 11] == 4 && nbytes == 2048) { // blosc header of 512 floats
                const int64_t bad = -100000;
                std::memcpy(&b[i], &bad, 8);
                ++found;
            }
        }
        REQUIRE(found >= 1);
        writeText(t / "blosc.vdb", b);
        expectRefused("info " + (t / "blosc.vdb"), "blosc.vdb", "uncompressed chunk of 100000 bytes");
        expectRefused("render " + (t / "blosc.vdb") + " -o " + (t / "b.exr") + " --res 16x16", "blosc.vdb", "100000 bytes");
        expectRefused("convert " + (t / "blosc.vdb") + " -o " + (t / "b.nvdb") + " --encoding fp8", "blosc.vdb", "100000 bytes");
    }
    // A root table of 0xFFFFFFFF tiles (OpenVDB loops that often).
    {
        auto g = openvdb::FloatGrid::create(0.25f);
        g->setName("s");
        g->tree().addTile(3, openvdb::Coord(8192, 0, 0), -0.25f, false);
        g->tree().setValue(openvdb::Coord(1, 2, 3), 0.0f);
        writeGrid(t / "tiles.vdb", g, openvdb::io::COMPRESS_ACTIVE_MASK);
        std::string b = readText(t / "tiles.vdb");
        const float bg = 0.25f;
        const uint32_t one = 1;
        const std::string pattern = bytesOf(&bg, 4) + bytesOf(&one, 4) + bytesOf(&one, 4);
        const size_t at = b.find(pattern);
        REQUIRE(at != std::string::npos);
        const uint32_t many = 0xFFFFFFFFu;
        std::memcpy(&b[at + 4], &many, 4);
        writeText(t / "tiles.vdb", b);
        expectRefused("info " + (t / "tiles.vdb"), "tiles.vdb", "root table of 4294967295 tiles");
        expectRefused("render " + (t / "tiles.vdb") + " -o " + (t / "t.exr") + " --res 16x16", "tiles.vdb", "");
    }
    // Voxels near INT_MAX: every node bound and NanoVDB statistic would overflow int32.
    {
        auto g = openvdb::FloatGrid::create(3.0f);
        g->setName("s");
        g->setGridClass(openvdb::GRID_LEVEL_SET);
        g->tree().setValue(openvdb::Coord(2147483000, 0, 0), -1.0f);
        g->tree().setValue(openvdb::Coord(2147483001, 0, 0), 1.0f);
        writeGrid(t / "far.vdb", g, openvdb::io::COMPRESS_ACTIVE_MASK);
        for (const std::string& cmd : std::vector<std::string>{
                 "info " + (t / "far.vdb"), "render " + (t / "far.vdb") + " -o " + (t / "f.exr") + " --res 16x16",
                 "convert " + (t / "far.vdb") + " -o " + (t / "f.nvdb") + " --encoding fp8"})
            expectRefused(cmd, "far.vdb", "outside the index range");
        CHECK(!std::filesystem::exists(t / "f.nvdb"));
    }
}

TEST_CASE("meshes: headers, numbers and indices OpenMesh would trust are refused first") {
    TempDir t;
    struct Case {
        std::string file, content, expect;
    };
    std::string nanStl(80, '\0');
    const uint32_t one = 1;
    nanStl += bytesOf(&one, 4);
    const float tri[12] = {0, 0, 1, 0, 0, 0, 1, 0, 0, std::nanf(""), 1, 0};
    nanStl += bytesOf(tri, sizeof tri) + std::string(2, '\0');
    const std::vector<Case> cases = {
        {"huge.obj", "v 0 0 0\nv 1e308 0 0\nv 0 1 0\nf 1 2 3\n", "at most 1e+12"},
        {"slash.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf /1 2 3\n", "is not v, v/t, v//n or v/t/n"},
        {"nan.stl", nanStl, "non-finite coordinate"},
        {"inf.stl", "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex inf 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid s\n",
         "non-finite coordinate"},
        {"count.off", "OFF\n100000000 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "is more than a file"},
        {"header.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 8\npropertplyy floa\nformt x\n\n0 -1 0 0\n", "header"},
        {"count.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 1000000\nproperty float x\nproperty float y\n"
                      "property float z\nend_header\n",
         "is more than a file"},
    };
    for (const auto& c : cases) {
        CAPTURE(c.file);
        writeText(t / c.file, c.content);
        expectRefused("convert " + (t / c.file) + " -o " + (t / (c.file + ".vdb")) + " --voxel-size 0.1", c.file, c.expect);
        CHECK(!std::filesystem::exists(t / (c.file + ".vdb")));
    }
}

namespace {

/// A NIfTI-1 .nii of dims^3 uint8 voxels (a centred ball), pixdim, optional sform.
std::string nifti(int n, float pixdim, const float* sform, size_t keepData = ~size_t(0)) {
    std::string h(352, '\0');
    auto put = [&](size_t at, const void* v, size_t bytes) { std::memcpy(&h[at], v, bytes); };
    const int32_t size = 348;
    put(0, &size, 4);
    const int16_t dim[8] = {3, int16_t(n), int16_t(n), int16_t(n), 1, 1, 1, 1};
    put(40, dim, sizeof dim);
    const int16_t type[2] = {2, 8}; // DT_UINT8, 8 bits
    put(70, type, sizeof type);
    const float pix[8] = {1, pixdim, pixdim, pixdim, 1, 1, 1, 1};
    put(76, pix, sizeof pix);
    const float offset = 352, slope[2] = {1, 0};
    put(108, &offset, 4);
    put(112, slope, sizeof slope);
    const int16_t codes[2] = {0, int16_t(sform ? 1 : 0)};
    put(252, codes, sizeof codes);
    if (sform) put(280, sform, 12 * sizeof(float));
    h.replace(344, 4, std::string("n+1\0", 4));
    std::string data;
    for (int z = 0; z < n; ++z)
        for (int y = 0; y < n; ++y)
            for (int x = 0; x < n; ++x) {
                const double c = (n - 1) / 2.0, r = n / 3.0;
                data += char((x - c) * (x - c) + (y - c) * (y - c) + (z - c) * (z - c) <= r * r ? 1 : 0);
            }
    return h + data.substr(0, std::min(keepData, data.size()));
}

} // namespace

TEST_CASE("masks: spacings, data sizes and data files are checked before any work") {
    TempDir t;
    // A sound volume first, so that each refusal below is the damage's doing.
    writeText(t / "ok.nii", nifti(12, 1.0f, nullptr));
    const auto ok = runLimited("convert " + (t / "ok.nii") + " -o " + (t / "ok.vdb"));
    REQUIRE_MESSAGE(ok.status == 0, ok.output);

    writeText(t / "tiny.nii", nifti(12, 1e-30f, nullptr));
    expectRefused("convert " + (t / "tiny.nii") + " -o " + (t / "x.vdb"), "tiny.nii", "voxel spacing along axis 0 is 1e-30");
    writeText(t / "half.nii", nifti(12, 1.0f, nullptr, 12 * 12 * 6));
    expectRefused("convert " + (t / "half.nii") + " -o " + (t / "x.vdb"), "half.nii", "the data is truncated");
    const float nanSform[12] = {std::nanf(""), 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    writeText(t / "nan.nii", nifti(12, 1.0f, nanSform));
    expectRefused("convert " + (t / "nan.nii") + " -o " + (t / "x.vdb"), "nan.nii", "sform matrix has a non-finite entry");
    // A .nii.gz cut in half.
    REQUIRE(runProgram("gzip -c", (t / "ok.nii") + " > " + (t / "ok.nii.gz")).status == 0);
    const std::string gz = readText(t / "ok.nii.gz");
    writeText(t / "cut.nii.gz", gz.substr(0, gz.size() / 2));
    expectRefused("convert " + (t / "cut.nii.gz") + " -o " + (t / "x.vdb"), "cut.nii.gz", "truncated");

    // NRRD spacings of 1 1 1e5: a 16^3 volume resampled to 16 x 16 x 1.6 million.
    std::string nrrd = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 16 16 16\nspacings: 1 1 1e5\nencoding: raw\n\n";
    nrrd += std::string(16 * 16 * 16, '\1');
    writeText(t / "aniso.nrrd", nrrd);
    expectRefused("convert " + (t / "aniso.nrrd") + " -o " + (t / "x.vdb"), "aniso.nrrd", "differ by a factor of 100000");
    // Detached data that is a device or a pipe: refused, not read forever or waited on.
    const std::string head = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 8 8 8\nencoding: raw\ndata file: ";
    writeText(t / "zero.nhdr", head + "/dev/zero\n");
    expectRefused("convert " + (t / "zero.nhdr") + " -o " + (t / "x.vdb"), "/dev/zero", "not a regular file");
    REQUIRE(::mkfifo((t / "fifo.raw").c_str(), 0600) == 0);
    writeText(t / "fifo.nhdr", head + "fifo.raw\n");
    expectRefused("convert " + (t / "fifo.nhdr") + " -o " + (t / "x.vdb"), "fifo.raw", "not a regular file");
    CHECK(!std::filesystem::exists(t / "x.vdb"));
}
