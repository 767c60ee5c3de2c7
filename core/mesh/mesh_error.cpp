#include "core/mesh/mesh_error.h"

#include "core/mesh/mesh_bvh.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <optional>
#include <vector>

namespace dmap {

MeshErrorStats measureMeshBandError(const openvdb::FloatGrid& grid, const TriangleMesh& mesh,
                                    bool measureSign, bool threaded, const std::vector<openvdb::Vec3I>& signTriangles) {
    MeshErrorStats st;
    const uint64_t active = grid.activeVoxelCount();
    if (active == 0 || mesh.triangles.empty()) return st;
    const uint64_t stride = std::max<uint64_t>(1, active / kMeshErrorSamples);
    std::vector<std::pair<openvdb::Coord, float>> samples;
    samples.reserve(size_t(active / stride + 1));
    uint64_t n = 0;
    for (auto it = grid.tree().cbeginValueOn(); it; ++it, ++n)
        if (n % stride == 0) samples.emplace_back(it.getCoord(), *it);

    const double vs = grid.voxelSize()[0];
    std::vector<double> err(samples.size());
    std::vector<char> agree(samples.size(), 1), agreeGiven(samples.size(), 1);
    const bool repaired = measureSign && !signTriangles.empty();
    const bool exact = double(mesh.triangles.size()) * double(samples.size()) <= kExactWindingBudget;
    tbb::task_arena arena(threaded ? tbb::task_arena::automatic : 1);
    arena.execute([&] {
        const TriangleBvh bvh(mesh.points, mesh.triangles, threaded);
        std::optional<TriangleBvh> signBvh;
        if (repaired) signBvh.emplace(mesh.points, signTriangles, threaded);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, samples.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const Vec3d p = grid.transform().indexToWorld(samples[i].first);
                const double d = bvh.distance(p);
                err[i] = std::abs(std::abs(double(samples[i].second)) - d) / vs;
                if (measureSign && d < kOnSurfaceVoxels * vs) {
                    agree[i] = 2; // on a triangle: no sign to agree with
                } else if (measureSign) {
                    auto winding = [&](const TriangleBvh& b) { return exact ? b.windingNumberExact(p) : b.windingNumber(p, kReferenceBeta); };
                    const bool in = samples[i].second < 0;
                    agree[i] = in == (winding(repaired ? *signBvh : bvh) > 0.5);
                    if (repaired) agreeGiven[i] = in == (winding(bvh) > 0.5);
                }
            }
        });
    });
    double sum = 0.0;
    uint64_t agreeCount = 0, agreeGivenCount = 0, signSamples = 0;
    for (size_t i = 0; i < samples.size(); ++i) {
        st.maxAbsVoxels = std::max(st.maxAbsVoxels, err[i]);
        sum += err[i];
        if (agree[i] == 2) continue;
        ++signSamples;
        agreeCount += agree[i] ? 1 : 0;
        agreeGivenCount += agreeGiven[i] ? 1 : 0;
    }
    st.samples = samples.size();
    st.meanAbsVoxels = sum / double(samples.size());
    if (measureSign) {
        st.signAgreement = signSamples ? double(agreeCount) / double(signSamples) : 1.0;
        st.signReference = std::string(exact ? "exact" : "hierarchical beta 4") +
                           (repaired ? ", of the triangles the sign used (duplicates dropped, patches oriented)" : "");
        if (repaired) st.signAgreementAsGiven = signSamples ? double(agreeGivenCount) / double(signSamples) : 1.0;
    }
    return st;
}

} // namespace dmap
