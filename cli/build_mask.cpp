// Mask sources: a segmentation volume -> one distance grid per selected label, through
// constrained elastic surface nets (core/surface_nets.h) and the mesh path
// (core/mesh_sdf.h), or one of the baselines (core/mask_baselines.h).
#include "cli/build.h"
#include "vdbio/mask_io.h"

#include "core/base/errors.h"
#include "core/mask/mask_baselines.h"
#include "core/mesh/mesh_sdf.h"
#include "core/mask/surface_nets.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <optional>
#include <sstream>

namespace dmap {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// Sign agreement below which the net's distance is recomputed with winding-number signs
/// (the target for cesn: 0.999 of the mask's voxel centres on the right side).
constexpr double kMinSignAgreement = 0.999;

/// The Gaussian baseline's sigma, in voxels (the reference figure of the issue: sigma 1).
constexpr double kGaussianSigmaVoxels = 1.0;

/// "1-5, 7, 9-12" for messages.
std::string describeLabels(const std::map<int, uint64_t>& present) {
    std::ostringstream s;
    int runStart = 0, prev = 0;
    bool open = false;
    auto flush = [&]() {
        if (!open) return;
        if (s.tellp() > 0) s << ", ";
        s << runStart;
        if (prev != runStart) s << "-" << prev;
    };
    for (const auto& [l, n] : present) {
        if (open && l == prev + 1) {
            prev = l;
            continue;
        }
        flush();
        runStart = prev = l;
        open = true;
    }
    flush();
    return s.str().empty() ? "none" : s.str();
}

struct Selection {
    std::string name;  ///< grid name
    std::string what;  ///< for messages: "label 5", "voxels > 0"
    enum Kind { Positive, AtLeast, Equal } kind = Positive;
    float value = 0.0f; ///< the threshold or label
    /// Inline, not a std::function: it runs for every voxel, twice.
    bool inside(float x) const { return kind == Positive ? x > 0.0f : kind == AtLeast ? x >= value : x == value; }
};

/// The inside voxels of one selection, cropped to their bounding box grown by `pad`.
BinaryMask cropMask(const MaskVolume& v, const Vec3d& spacing, const Selection& sel, int pad, uint64_t& count) {
    std::array<int, 3> lo{v.dims[0], v.dims[1], v.dims[2]}, hi{-1, -1, -1};
    count = 0;
    for (int k = 0; k < v.dims[2]; ++k)
        for (int j = 0; j < v.dims[1]; ++j) {
            const float* row = &v.values[(size_t(k) * v.dims[1] + j) * v.dims[0]];
            for (int i = 0; i < v.dims[0]; ++i)
                if (sel.inside(row[i])) {
                    ++count;
                    lo = {std::min(lo[0], i), std::min(lo[1], j), std::min(lo[2], k)};
                    hi = {std::max(hi[0], i), std::max(hi[1], j), std::max(hi[2], k)};
                }
        }
    BinaryMask m;
    m.spacing = spacing;
    if (count == 0) return m;
    for (int a = 0; a < 3; ++a) {
        m.offset[size_t(a)] = lo[size_t(a)] - pad;
        m.dims[size_t(a)] = hi[size_t(a)] - lo[size_t(a)] + 1 + 2 * pad;
    }
    m.inside.assign(size_t(m.dims[0]) * m.dims[1] * m.dims[2], 0);
    for (int k = 0; k < m.dims[2]; ++k)
        for (int j = 0; j < m.dims[1]; ++j)
            for (int i = 0; i < m.dims[0]; ++i) {
                const int x = i + m.offset[0], y = j + m.offset[1], z = k + m.offset[2];
                if (x < 0 || y < 0 || z < 0 || x >= v.dims[0] || y >= v.dims[1] || z >= v.dims[2]) continue;
                m.inside[m.index(i, j, k)] = sel.inside(v.values[(size_t(z) * v.dims[1] + y) * v.dims[0] + x]);
            }
    return m;
}

} // namespace

std::vector<BuiltObject> buildMaskObject(const SceneObject& o, const MaskSource& src, const BuildOptions& opt) {
    const auto t0 = Clock::now();
    const std::string file = src.path.filename().string();
    const MaskVolume vol = readMaskVolume(src);
    const double loadSeconds = since(t0);

    // World frame: column a of vol.axes = spacing[a] * unit direction a.
    Vec3d spacing;
    MaskFrame frame;
    for (int a = 0; a < 3; ++a) {
        const Vec3d col(vol.axes(0, a), vol.axes(1, a), vol.axes(2, a));
        spacing[a] = col.length();
        for (int r = 0; r < 3; ++r) frame.linear(r, a) = col[r] / spacing[a];
    }
    frame.translation = vol.origin;

    NetMethod method;
    if (src.method == "cesn") method = NetMethod::Cesn;
    else if (src.method == "cesn-paper") method = NetMethod::Paper;
    else if (src.method == "naive") method = NetMethod::Naive;
    else if (src.method == "gaussian" || src.method == "edt") method = NetMethod::Naive; // not a net method
    else throw UserError("method \"" + src.method + "\" is unknown; valid: cesn, cesn-paper, naive, gaussian, edt");

    // Which voxels are inside, per output grid.
    std::vector<Selection> sels;
    if (src.threshold) {
        const float t = float(*src.threshold);
        std::ostringstream w;
        w << "voxels >= " << *src.threshold;
        sels.push_back({o.name, w.str(), Selection::AtLeast, t});
    } else if (src.labels.empty() && !src.allLabels) {
        sels.push_back({o.name, "voxels > 0", Selection::Positive, 0.0f});
    } else {
        if (!vol.integerValued)
            throw UserError(src.path.string() + ": labels need integer voxel values, but this " + vol.format +
                            " volume has fractional values; use --threshold T for grey data");
        std::map<int, uint64_t> present;
        for (float x : vol.values)
            if (x > 0) ++present[int(x)];
        std::vector<int> wanted = src.labels;
        if (src.allLabels) {
            if (present.empty()) throw UserError(src.path.string() + ": --labels all: the volume has no label > 0");
            wanted.clear();
            for (const auto& pl : present) wanted.push_back(pl.first);
        }
        for (int l : wanted) {
            if (!present.count(l))
                throw UserError(src.path.string() + ": label " + std::to_string(l) + " does not occur in the volume; labels present: " +
                                describeLabels(present));
            const float fl = float(l);
            sels.push_back({"label_" + std::to_string(l), "label " + std::to_string(l), Selection::Equal, fl});
        }
    }

    const double minSpacing = std::min(spacing[0], std::min(spacing[1], spacing[2]));
    std::vector<BuiltObject> out;
    for (size_t si = 0; si < sels.size(); ++si) {
        const Selection& sel = sels[si];
        const auto tObj = Clock::now();
        BuiltObject b;
        b.name = sel.name;
        b.halfWidth = opt.halfWidth ? *opt.halfWidth : o.halfWidth;
        b.encoding = opt.encoding ? *opt.encoding : o.encoding;
        b.sourceDescription = "mask " + file + " " + sel.what + " (" + src.method + ")";
        if (si == 0) b.stages.emplace_back("load", loadSeconds);

        auto tStage = Clock::now();
        uint64_t count = 0;
        const int pad = src.method == "gaussian" ? int(std::ceil(kGaussianRadiusSigmas * kGaussianSigmaVoxels)) : 1;
        BinaryMask mask = cropMask(vol, spacing, sel, pad, count);
        if (count == 0)
            throw UserError(src.path.string() + ": the mask is empty: no voxel is inside (" + sel.what +
                            "); check --label/--labels/--threshold (the " + vol.format + " volume has values in [" +
                            std::to_string(*std::min_element(vol.values.begin(), vol.values.end())) + ", " +
                            std::to_string(*std::max_element(vol.values.begin(), vol.values.end())) + "])");
        b.stages.emplace_back("select", since(tStage));

        // Grid voxel size: command line, else resolution, else the scene's, else the smallest spacing.
        BBoxd wb;
        for (int c = 0; c < 8; ++c)
            wb.expand(frame.toWorld(mask.position((c & 1) ? mask.dims[0] : 0, (c >> 1 & 1) ? mask.dims[1] : 0,
                                                  (c >> 2 & 1) ? mask.dims[2] : 0)));
        if (opt.voxelSize || opt.resolution) b.voxelSize = resolveVoxelSize(o, opt, wb);
        else b.voxelSize = o.voxelSizeSet ? o.voxelSize : minSpacing;

        nlohmann::json info;
        info["dims"] = {vol.dims[0], vol.dims[1], vol.dims[2]};
        info["spacing"] = {spacing[0], spacing[1], spacing[2]};
        info["foreground_voxels"] = count;
        info["method"] = src.method;
        info["format"] = vol.format;
        info["selection"] = sel.what;

        std::optional<TriangleMesh> lastMesh;
        if (src.method == "edt") {
            tStage = Clock::now();
            const std::vector<float> field = signedEdt(mask, opt.threaded);
            b.stages.emplace_back("edt", since(tStage));
            tStage = Clock::now();
            b.grid = sampleLatticeBand(mask, frame, field, float(1e30), b.voxelSize, b.halfWidth, opt.threaded);
            b.stages.emplace_back("distance", since(tStage));
            info["iterations"] = 0;
            info["energy_initial"] = nullptr;
            info["energy_final"] = nullptr;
        } else {
            BinaryMask netMask = mask;
            std::vector<float> smooth;
            if (src.method == "gaussian") {
                tStage = Clock::now();
                smooth = gaussianSmooth(mask, kGaussianSigmaVoxels, opt.threaded);
                for (size_t i = 0; i < smooth.size(); ++i) netMask.inside[i] = smooth[i] >= 0.5f;
                b.stages.emplace_back("smooth", since(tStage));
            }
            if (netMask.countInside() == 0) {
                b.warnings.push_back(b.name + ": Gaussian smoothing (sigma " + std::to_string(kGaussianSigmaVoxels) +
                                     " voxel) erased " + sel.what + " (no voxel stays >= 0.5), so its grid is empty; use --method cesn");
                b.grid = openvdb::FloatGrid::create(float(b.halfWidth * b.voxelSize));
                b.grid->setTransform(openvdb::math::Transform::createLinearTransform(b.voxelSize));
                b.grid->setGridClass(openvdb::GRID_LEVEL_SET);
                info["iterations"] = 0;
                info["energy_initial"] = nullptr;
                info["energy_final"] = nullptr;
            } else {
                tStage = Clock::now();
                SurfaceNet net = buildSurfaceNet(netMask, opt.threaded);
                if (src.method == "gaussian") placeNodesAtCrossings(net, netMask, smooth, 0.5f, 0.0f, opt.threaded);
                b.stages.emplace_back("net", since(tStage));
                tStage = Clock::now();
                RelaxOptions ro;
                ro.method = method;
                ro.maxIterations = src.iterations;
                ro.threaded = opt.threaded;
                const RelaxResult rr = relaxNet(net, netMask, ro);
                b.stages.emplace_back("relax", since(tStage));
                if (!rr.converged) {
                    std::ostringstream w;
                    w << b.name << ": the " << src.method << " relaxation stopped at its iteration budget of "
                      << rr.iterations << " iterations before converging (energy " << rr.energyInitial << " -> "
                      << rr.energyFinal << "); the surface is usable but not fully relaxed; raise --iterations";
                    b.warnings.push_back(w.str());
                }
                tStage = Clock::now();
                TriangleMesh mesh = triangulateNet(net, netMask);
                for (auto& p : mesh.points) p = frame.toWorld(p);
                if (frame.linear.det() < 0) // a mirroring frame (e.g. a NIfTI sform with x flipped)
                    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
                b.stages.emplace_back("triangulate", since(tStage));
                tStage = Clock::now();
                MeshBandOptions mo;
                mo.voxelSize = b.voxelSize;
                mo.halfWidth = b.halfWidth;
                mo.sign = SignMethod::Flood; // the net is closed and outward-oriented
                mo.threaded = opt.threaded;
                MeshBandResult r = meshToNarrowBand(mesh, mo);
                b.grid = r.grid;
                lastMesh = std::move(mesh);
                b.stages.emplace_back("distance", since(tStage));
                for (const auto& st : r.stages) b.stages.emplace_back("distance/" + st.first, st.second);
                info["iterations"] = rr.iterations;
                info["converged"] = rr.converged;
                info["energy_initial"] = rr.energyInitial;
                info["energy_final"] = rr.energyFinal;
                info["energy"] = rr.energyName;
                info["energies"] = rr.energies;
                info["nodes"] = net.nodes.size();
                info["triangles"] = lastMesh->triangles.size();
                info["ambiguous_cubes"] = net.ambiguousCubes;
            }
        }
        tStage = Clock::now();
        double agreement = b.grid->tree().empty() ? 0.0 : signAgreement(*b.grid, mask, frame, opt.threaded);
        b.stages.emplace_back("sign_check", since(tStage));
        if (lastMesh && agreement < kMinSignAgreement) {
            // meshToVolume's voxel flood can mislabel voxels between sheets closer than a
            // voxel (one-voxel folds); the generalised winding number is exact for the
            // closed net, at several times the cost, so it is used only when needed.
            tStage = Clock::now();
            MeshBandOptions mo;
            mo.voxelSize = b.voxelSize;
            mo.halfWidth = b.halfWidth;
            mo.sign = SignMethod::Winding;
            mo.threaded = opt.threaded;
            b.grid = meshToNarrowBand(*lastMesh, mo).grid;
            b.stages.emplace_back("distance_winding", since(tStage));
            tStage = Clock::now();
            info["sign_agreement_flood"] = agreement;
            agreement = signAgreement(*b.grid, mask, frame, opt.threaded);
            b.stages.emplace_back("sign_check_winding", since(tStage));
        }
        info["sign_method"] = lastMesh ? (info.contains("sign_agreement_flood") ? "winding" : "flood") : "none";
        info["sign_agreement"] = agreement;
        b.grid->setName(b.name);
        b.extra["mask"] = info;
        b.seconds = since(tObj) + (si == 0 ? loadSeconds : 0.0);
        out.push_back(std::move(b));
    }
    return out;
}

} // namespace dmap
