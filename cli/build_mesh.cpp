// Mesh sources: file -> TriangleMesh (mesh_io) -> exact narrow band with a robust
// sign (core/mesh/mesh_sdf.h) -> error against an independent BVH (core/mesh/mesh_error.h).
#include "cli/build.h"
#include "vdbio/mesh_io.h"

#include "core/base/errors.h"
#include "core/mesh/mesh_error.h"
#include "core/mesh/mesh_sdf.h"

#include <chrono>
#include <memory>
#include <sstream>

namespace dmap {
namespace {

/// Voxels along the longest bounding-box side when neither the command line
/// (--voxel-size, --resolution) nor the scene gives a voxel size: fine enough for a
/// faithful surface, small enough (a few million band voxels) to convert in seconds.
constexpr int kDefaultMeshResolution = 256;

double secondsSince(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

SignMethod parseSign(const std::string& s, const std::filesystem::path& path) {
    if (s == "auto") return SignMethod::Auto;
    if (s == "flood") return SignMethod::Flood;
    if (s == "winding") return SignMethod::Winding;
    if (s == "unsigned") return SignMethod::Unsigned;
    throw UserError(path.string() + ": sign method \"" + s + "\" is unknown; valid: auto, flood, winding, unsigned");
}

/// A mesh grid's report "error" block.
nlohmann::json meshErrorJson(const MeshErrorStats& err) {
    nlohmann::json e = {{"max_abs_voxels", err.maxAbsVoxels},
                        {"mean_abs_voxels", err.meanAbsVoxels},
                        {"samples", err.samples},
                        {"reference", "exact point-triangle distance (BVH, independent of the band engines)"}};
    if (err.signAgreement >= 0) {
        e["sign_agreement"] = err.signAgreement;
        e["sign_reference"] = err.signReference;
        if (err.signAgreementAsGiven >= 0) e["sign_agreement_as_given"] = err.signAgreementAsGiven;
    } else {
        e["sign_agreement"] = nullptr;
    }
    return e;
}

} // namespace

std::vector<BuiltObject> buildMeshObject(const SceneObject& o, const MeshSource& src, const BuildOptions& opt) {
    const auto t0 = std::chrono::steady_clock::now();
    BuiltObject b;
    b.name = o.name;
    b.halfWidth = opt.halfWidth ? *opt.halfWidth : o.halfWidth;
    b.encoding = opt.encoding ? *opt.encoding : o.encoding;
    const SignMethod sign = parseSign(src.sign, src.path);

    MeshFileInfo info;
    auto meshRead = std::make_shared<TriangleMesh>(readMeshFile(src.path, &info));
    if (src.upAxis == "z") // Blender's OBJ import: +90 degrees about X, exact (a signed permutation)
        for (openvdb::Vec3d& p : meshRead->points) p = openvdb::Vec3d(p[0], -p[2], p[1]);
    const std::shared_ptr<const TriangleMesh> meshOwner = std::move(meshRead);
    const TriangleMesh& mesh = *meshOwner;
    addStage(b, "load", secondsSince(t0));

    const BBoxd bounds = meshBounds(mesh);
    if (!opt.voxelSize && !opt.resolution && !o.voxelSizeSet) {
        BuildOptions withRes = opt;
        withRes.resolution = kDefaultMeshResolution;
        b.voxelSize = resolveVoxelSize(o, withRes, bounds);
        std::ostringstream s;
        s << "no voxel size given for mesh " << src.path.filename().string() << "; using resolution "
          << kDefaultMeshResolution << " along the longest side (voxel size " << b.voxelSize << ")";
        b.warnings.push_back(s.str());
    } else {
        b.voxelSize = resolveVoxelSize(o, opt, bounds);
    }

    MeshBandOptions mo;
    mo.voxelSize = b.voxelSize;
    mo.halfWidth = b.halfWidth;
    mo.sign = sign;
    mo.engine = src.engine == "openvdb" ? MeshEngine::OpenVdb : MeshEngine::Dmap;
    mo.threaded = opt.threaded;
    MeshBandResult r;
    try {
        r = meshToNarrowBand(mesh, mo);
    } catch (const ResourceError& e) {
        throw ResourceError(src.path.string() + ": " + e.what());
    } catch (const UserError& e) {
        throw UserError(src.path.string() + ": " + e.what());
    }
    b.grid = r.grid;
    b.grid->setName(b.name);
    for (const auto& st : r.stages) addStage(b, st.first, st.second);

    const auto tErr = std::chrono::steady_clock::now();
    const MeshErrorStats err = measureMeshBandError(*b.grid, mesh, r.signUsed != SignMethod::Unsigned, opt.threaded, r.signTriangles);
    addStage(b, "error", secondsSince(tErr));

    const MeshTopology& t = r.topology;
    b.extra["mesh"] = {{"path", src.path.string()},
                       {"format", info.format},
                       {"compressed", info.compressed},
                       {"polygons", info.polygons},
                       {"vertices", t.vertices},
                       {"triangles", t.triangles},
                       {"boundary_edges", t.boundaryEdges},
                       {"nonmanifold_edges", t.nonmanifoldEdges},
                       {"inconsistent_edges", t.inconsistentEdges},
                       {"degenerate_triangles", t.degenerateTriangles},
                       {"duplicate_triangles", t.duplicateTriangles},
                       {"flipped_triangles", t.flippedTriangles},
                       {"rim_blocks", t.rimBlocks},
                       {"components", t.components},
                       {"sign_requested", toString(sign)},
                       {"sign_method", toString(r.signUsed)},
                       {"engine", toString(mo.engine)},
                       {"up_axis", src.upAxis}};
    b.extra["error"] = meshErrorJson(err);
    // The same measurement of the values an encoding stores (.nvdb fp16 / fp8).
    const bool measureSign = r.signUsed != SignMethod::Unsigned;
    b.measureStored = [meshOwner, measureSign, threaded = opt.threaded, tris = r.signTriangles](const openvdb::FloatGrid& stored) {
        return meshErrorJson(measureMeshBandError(stored, *meshOwner, measureSign, threaded, tris));
    };

    if (sign == SignMethod::Flood && (t.boundaryEdges > 0 || t.nonmanifoldEdges > 0)) {
        std::ostringstream s;
        s << src.path.filename().string() << " is not closed (" << t.boundaryEdges << " boundary edges, "
          << t.nonmanifoldEdges << " non-manifold edges); --sign flood counts ray crossings, which are wrong along rays through a hole; --sign winding is meant for such meshes";
        b.warnings.push_back(s.str());
    }
    std::ostringstream d;
    d << "mesh " << src.path.filename().string() << " (" << t.triangles << " triangles, sign " << toString(r.signUsed) << ")";
    b.sourceDescription = d.str();
    b.seconds = secondsSince(t0);
    std::vector<BuiltObject> out;
    out.push_back(std::move(b));
    return out;
}

} // namespace dmap
