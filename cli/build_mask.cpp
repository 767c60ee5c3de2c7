// Mask sources: a segmentation volume -> one distance grid per selected label, through
// constrained elastic surface nets (core/mask/surface_nets.h) and the mesh path
// (core/mesh/mesh_sdf.h), or one of the baselines (core/mask/mask_baselines.h).
#include "cli/build.h"
#include "vdbio/mask_io.h"

#include "core/base/errors.h"
#include "core/grid/encoding.h"
#include "core/mask/mask_baselines.h"
#include "core/mesh/mesh_sdf.h"
#include "core/mask/surface_nets.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <optional>
#include <sstream>
#include <type_traits>

namespace dmap {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// Sign agreement below which the net's distance is recomputed with winding-number
/// signs: 0.999 of the mask's voxel centres on the right side.
constexpr double kMinSignAgreement = 0.999;
/// How far (voxels, beyond the encoding's rounding bound) every boundary centre is put on its
/// side of zero by the sign repair.
constexpr double kSignMarginVoxels = 0.01;

/// The Gaussian baseline's sigma, in voxels.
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

/// The world frame of the volume: column a of vol.axes is spacing[a] times the
/// unit direction of axis a.
MaskFrame maskFrame(const MaskVolume& vol, Vec3d& spacing) {
    MaskFrame frame;
    for (int a = 0; a < 3; ++a) {
        const Vec3d col(vol.axes(0, a), vol.axes(1, a), vol.axes(2, a));
        spacing[a] = col.length();
        for (int r = 0; r < 3; ++r) frame.linear(r, a) = col[r] / spacing[a];
    }
    frame.translation = vol.origin;
    return frame;
}

NetMethod netMethod(const std::string& method) {
    if (method == "cesn") return NetMethod::Cesn;
    if (method == "cesn-paper") return NetMethod::Paper;
    if (method == "naive") return NetMethod::Naive;
    if (method == "crossings") return NetMethod::Crossings; // nodes placed by buildNet, not relaxed
    if (method == "gaussian" || method == "edt" || method == "auto") return NetMethod::Naive; // not a net method
    throw UserError("method \"" + method + "\" is unknown; valid: " + maskMethodList());
}

/// Which voxels are inside, per output grid: a threshold, every voxel > 0, or the
/// listed (or all) labels, each of which must occur in the volume.
std::vector<Selection> selections(const SceneObject& o, const MaskSource& src, const MaskVolume& vol) {
    std::vector<Selection> sels;
    if (src.threshold) {
        std::ostringstream w;
        w << "voxels >= " << *src.threshold;
        sels.push_back({o.name, w.str(), Selection::AtLeast, float(*src.threshold)});
        return sels;
    }
    if (src.labels.empty() && !src.allLabels) {
        sels.push_back({o.name, "voxels > 0", Selection::Positive, 0.0f});
        return sels;
    }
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
        sels.push_back({"label_" + std::to_string(l), "label " + std::to_string(l), Selection::Equal, float(l)});
    }
    return sels;
}

/// Runs `f` and appends its seconds to `b.stages` under `name`.
template <class F>
auto timed(BuiltObject& b, const std::string& name, F&& f) {
    const auto t = Clock::now();
    if constexpr (std::is_void_v<decltype(f())>) {
        f();
        addStage(b, name, since(t));
    } else {
        auto r = f();
        addStage(b, name, since(t));
        return r;
    }
}

/// What one selection's build needs besides its BuiltObject.
struct MaskJob {
    const MaskSource& src;
    const Selection& sel;
    const BinaryMask& mask;
    const MaskFrame& frame;
    bool threaded;
};

void noRelaxation(nlohmann::json& info) {
    info["iterations"] = 0;
    info["energy_initial"] = nullptr;
    info["energy_final"] = nullptr;
}

/// The EDT baseline: signed Euclidean distances of the voxel lattice, sampled.
void buildEdt(const MaskJob& j, BuiltObject& b, nlohmann::json& info) {
    const std::vector<float> field = timed(b, "edt", [&] { return signedEdt(j.mask, j.threaded); });
    b.grid = timed(b, "distance", [&] {
        return sampleLatticeBand(j.mask, j.frame, field, float(1e30), b.voxelSize, b.halfWidth, j.threaded);
    });
    noRelaxation(info);
}

MeshBandOptions bandOptions(const BuiltObject& b, SignMethod sign, bool threaded) {
    MeshBandOptions mo;
    mo.voxelSize = b.voxelSize;
    mo.halfWidth = b.halfWidth;
    mo.sign = sign;
    mo.threaded = threaded;
    return mo;
}

/// Surface nets (cesn, cesn-paper, naive; crossings: nodes at the mask's binary
/// 0.5-crossings; gaussian: the net of the smoothed mask with nodes at its 0.5
/// crossings), relaxed, triangulated in world space, then
/// the mesh's exact band. Returns the mesh, or nothing if smoothing erased the mask.
std::optional<TriangleMesh> buildNet(const MaskJob& j, BuiltObject& b, nlohmann::json& info) {
    BinaryMask netMask = j.mask;
    std::vector<float> smooth;
    if (j.src.method == "gaussian")
        timed(b, "smooth", [&] {
            smooth = gaussianSmooth(j.mask, kGaussianSigmaVoxels, j.threaded);
            for (size_t i = 0; i < smooth.size(); ++i) netMask.inside[i] = smooth[i] >= 0.5f;
        });
    else if (j.src.method == "crossings")
        smooth.assign(j.mask.inside.begin(), j.mask.inside.end());
    if (netMask.countInside() == 0) {
        info["erased"] = true; // no sign repair either: the grid stays empty
        b.warnings.push_back(b.name + ": Gaussian smoothing (sigma " + std::to_string(kGaussianSigmaVoxels) + " voxel) erased " +
                             j.sel.what + " (no voxel stays >= 0.5), so its grid is empty; use --method cesn");
        b.grid = openvdb::FloatGrid::create(float(b.halfWidth * b.voxelSize));
        b.grid->setTransform(openvdb::math::Transform::createLinearTransform(b.voxelSize));
        b.grid->setGridClass(openvdb::GRID_LEVEL_SET);
        noRelaxation(info);
        return std::nullopt;
    }
    SurfaceNet net = timed(b, "net", [&] {
        SurfaceNet n = buildSurfaceNet(netMask, j.threaded);
        if (!smooth.empty()) placeNodesAtCrossings(n, netMask, smooth, 0.5f, 0.0f, j.threaded);
        return n;
    });
    const RelaxResult rr = timed(b, "relax", [&] {
        RelaxOptions ro;
        ro.method = netMethod(j.src.method);
        ro.maxIterations = j.src.iterations;
        ro.threaded = j.threaded;
        return relaxNet(net, netMask, ro);
    });
    if (!rr.converged) {
        std::ostringstream w;
        w << b.name << ": the " << j.src.method << " relaxation stopped at its iteration budget of " << rr.iterations
          << " iterations before converging (energy " << rr.energyInitial << " -> " << rr.energyFinal
          << "); the surface is usable but not fully relaxed; raise --iterations";
        b.warnings.push_back(w.str());
    }
    TriangleMesh mesh = timed(b, "triangulate", [&] {
        TriangleMesh m = triangulateNet(net, netMask);
        for (auto& p : m.points) p = j.frame.toWorld(p);
        if (j.frame.linear.det() < 0) // a mirroring frame (e.g. a NIfTI sform with x flipped)
            for (auto& t : m.triangles) std::swap(t[1], t[2]);
        return m;
    });
    // The net is closed and outward-oriented: flood-fill signs.
    MeshBandResult r = timed(b, "distance", [&] { return meshToNarrowBand(mesh, bandOptions(b, SignMethod::Flood, j.threaded)); });
    b.grid = r.grid;
    for (const auto& st : r.stages) addStage(b, "distance/" + st.first, st.second);
    info["iterations"] = rr.iterations;
    info["converged"] = rr.converged;
    info["energy_initial"] = rr.energyInitial;
    info["energy_final"] = rr.energyFinal;
    info["energy"] = rr.energyName;
    info["energies"] = rr.energies;
    info["nodes"] = net.nodes.size();
    info["triangles"] = mesh.triangles.size();
    info["ambiguous_cubes"] = net.ambiguousCubes;
    return mesh;
}

/// The sign agreement with the mask; below kMinSignAgreement a net's band is
/// rebuilt with winding-number signs. meshToVolume's voxel flood can mislabel
/// voxels between sheets closer than a voxel (one-voxel folds); the generalised
/// winding number is exact for the closed net but costs more, so only then.
void checkSigns(const MaskJob& j, const std::optional<TriangleMesh>& mesh, BuiltObject& b, nlohmann::json& info) {
    auto agreementOf = [&] { return b.grid->tree().empty() ? SignAgreement{0.0, 0.0, 0, 0} : signAgreement(*b.grid, j.mask, j.frame, j.threaded); };
    SignAgreement agreement = timed(b, "sign_check", agreementOf);
    if (mesh && agreement.all < kMinSignAgreement) {
        b.grid = timed(b, "distance_winding", [&] { return meshToNarrowBand(*mesh, bandOptions(b, SignMethod::Winding, j.threaded)).grid; });
        info["sign_agreement_flood"] = agreement.all;
        agreement = timed(b, "sign_check_winding", agreementOf);
    }
    info["sign_method"] = mesh ? (info.contains("sign_agreement_flood") ? "winding" : "flood") : "none";
    // Thresholding the output at 0 must give back the mask: every boundary centre is
    // put on its side of zero, with a margin that the encoding's rounding keeps.
    if (!info.contains("erased")) { // (an empty grid too: the edt of a 1-voxel rod samples to no band voxel)
        const double margin = (kSignMarginVoxels + errorBoundVoxels(b.encoding, b.halfWidth, b.voxelSize)) * b.voxelSize;
        const SignRepair rep = timed(b, "sign_repair", [&] { return repairBoundarySigns(*b.grid, j.mask, j.frame, margin); });
        info["sign_repair"] = {{"centres", rep.centres}, {"short_of_margin", rep.wrong},
                               {"voxels_changed", rep.voxelsChanged}, {"passes", rep.passes}, {"left_wrong", rep.left},
                               {"margin_voxels", margin / b.voxelSize}};
        info["boundary_voxels_wrong_before_repair"] = agreement.boundaryWrong;
        if (rep.voxelsChanged > 0) agreement = timed(b, "sign_check_repaired", agreementOf);
    }
    // sign_agreement is the boundary figure (the centres a wrong sign can reach);
    // sign_agreement_all counts every centre of the lattice grown by one voxel.
    info["sign_agreement"] = agreement.boundary;
    info["sign_agreement_boundary"] = agreement.boundary;
    info["sign_agreement_all"] = agreement.all;
    info["boundary_voxels"] = agreement.boundaryVoxels;
    info["boundary_voxels_wrong"] = agreement.boundaryWrong;
}

/// With a reference shape: how far the net (nodes and triangle centroids) and the
/// grid's zero crossings lie from its exact surface, in voxels of the grid; the
/// stored values' error against its exact distance is the "error" block, measured
/// on what the output stores.
void measureAgainstReference(const MaskJob& j, const std::optional<TriangleMesh>& mesh, BuiltObject& b, nlohmann::json& info) {
    const AnalyticSdf sdf(*j.src.reference);
    b.reference.emplace(sdf);
    const ExactDistance exact = [sdf](const Vec3d& p) { return sdf.distance(p); };
    const double vs = b.voxelSize;
    auto block = [&](const SurfaceError& e) {
        return nlohmann::json{{"mean_abs_voxels", e.meanAbs / vs}, {"max_abs_voxels", e.maxAbs / vs}, {"samples", e.samples}};
    };
    timed(b, "reference_error", [&] {
        info["reference"] = sdf.describe();
        if (mesh) info["net_error"] = block(meshError(*mesh, exact));
        info["crossing_error"] = block(surfaceError(*b.grid, exact));
        return 0;
    });
    const Encoding storage = b.encoding == Encoding::Half ? Encoding::Half : Encoding::Float;
    b.measureStored = [exact, storage](const openvdb::FloatGrid& g) {
        const ErrorStats e = measureGridError(g, storage, exact);
        return nlohmann::json{{"max_abs_voxels", e.maxAbsVoxels}, {"mean_abs_voxels", e.meanAbsVoxels}, {"samples", e.samples},
                              {"reference", "the exact distance of the mask's reference shape"}};
    };
    b.extra["error"] = b.measureStored(*b.grid);
}

/// One selection's grid: the cropped mask, the voxel size, the method, the sign check.
BuiltObject buildSelection(const SceneObject& o, const MaskSource& src, const MaskVolume& vol, const MaskFrame& frame,
                           const Vec3d& spacing, const Selection& sel, const BuildOptions& opt) {
    BuiltObject b;
    b.name = sel.name;
    b.halfWidth = opt.halfWidth ? *opt.halfWidth : o.halfWidth;
    b.encoding = opt.encoding ? *opt.encoding : o.encoding;
    b.sourceDescription = "mask " + src.path.filename().string() + " " + sel.what + " (" + src.method + ")";

    uint64_t count = 0;
    const int pad = src.method == "gaussian" ? int(std::ceil(kGaussianRadiusSigmas * kGaussianSigmaVoxels)) : 1;
    const BinaryMask mask = timed(b, "select", [&] { return cropMask(vol, spacing, sel, pad, count); });
    if (count == 0)
        throw UserError(src.path.string() + ": the mask is empty: no voxel is inside (" + sel.what +
                        "); check --label/--labels/--threshold (the " + vol.format + " volume has values in [" +
                        std::to_string(*std::min_element(vol.values.begin(), vol.values.end())) + ", " +
                        std::to_string(*std::max_element(vol.values.begin(), vol.values.end())) + "])");

    // Grid voxel size: command line, else resolution, else the scene's, else the smallest spacing.
    BBoxd wb;
    for (int c = 0; c < 8; ++c)
        wb.expand(frame.toWorld(mask.position((c & 1) ? mask.dims[0] : 0, (c >> 1 & 1) ? mask.dims[1] : 0,
                                              (c >> 2 & 1) ? mask.dims[2] : 0)));
    const double minSpacing = std::min(spacing[0], std::min(spacing[1], spacing[2]));
    if (opt.voxelSize || opt.resolution) b.voxelSize = resolveVoxelSize(o, opt, wb);
    else b.voxelSize = o.voxelSizeSet ? o.voxelSize : minSpacing;

    nlohmann::json info;
    info["dims"] = {vol.dims[0], vol.dims[1], vol.dims[2]};
    info["spacing"] = {spacing[0], spacing[1], spacing[2]};
    info["foreground_voxels"] = count;
    // --method auto: the method the mask's spacing and size call for (chooseMaskMethod).
    MaskSource chosen = src;
    if (src.method == "auto") {
        const MethodChoice c = chooseMaskMethod(mask);
        chosen.method = c.method;
        info["method_requested"] = "auto";
        info["method_rule"] = c.rule;
        info["anisotropy"] = c.anisotropy;
        info["size_slices"] = c.radiusSlices;
        b.sourceDescription = "mask " + src.path.filename().string() + " " + sel.what + " (auto: " + c.method + ")";
    }
    info["method"] = chosen.method;
    info["format"] = vol.format;
    info["selection"] = sel.what;

    const MaskJob job{chosen, sel, mask, frame, opt.threaded};
    std::optional<TriangleMesh> mesh;
    if (chosen.method == "edt") buildEdt(job, b, info);
    else mesh = buildNet(job, b, info);
    checkSigns(job, mesh, b, info);
    if (src.reference) measureAgainstReference(job, mesh, b, info);
    b.grid->setName(b.name);
    b.extra["mask"] = info;
    return b;
}

} // namespace

std::vector<BuiltObject> buildMaskObject(const SceneObject& o, const MaskSource& src, const BuildOptions& opt) {
    const auto t0 = Clock::now();
    const MaskVolume vol = readMaskVolume(src);
    const double loadSeconds = since(t0);
    Vec3d spacing;
    const MaskFrame frame = maskFrame(vol, spacing);
    netMethod(src.method); // an unknown method fails before any work
    const std::vector<Selection> sels = selections(o, src, vol);
    std::vector<BuiltObject> out;
    for (size_t si = 0; si < sels.size(); ++si) {
        const auto tObj = Clock::now();
        BuiltObject b = buildSelection(o, src, vol, frame, spacing, sels[si], opt);
        if (si == 0) b.stages.insert(b.stages.begin(), {"load", loadSeconds});
        b.seconds = since(tObj) + (si == 0 ? loadSeconds : 0.0);
        out.push_back(std::move(b));
    }
    return out;
}

} // namespace dmap
