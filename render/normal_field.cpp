#include "render/normal_field.h"

#include "render/march.h"

#include "core/base/errors.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <sstream>

namespace dmap {
namespace {

/// Voxels of padding beyond the Gaussian radius: the central difference reaches one
/// voxel further and trilinear interpolation one more.
constexpr int kFieldPadVoxels = 2;

template <typename BuildT>
std::shared_ptr<const NormalField> build(const nanovdb::NanoGrid<BuildT>& grid, const NormalsSpec& spec, bool threaded) {
    int radius = 0;
    if (spec.kind == NormalsSpec::Kind::Gaussian) {
        if (spec.gaussianSize != 7 && spec.gaussianSize != 13 && spec.gaussianSize != 19)
            throw UserError("normals gaussian support " + std::to_string(spec.gaussianSize) + " is not supported; valid: 7, 13, 19");
        radius = (spec.gaussianSize - 1) / 2;
    }
    const auto bbox = grid.indexBBox();
    std::array<int, 3> origin{0, 0, 0}, dims{1, 1, 1};
    if (!bbox.empty()) {
        const int pad = radius + kFieldPadVoxels;
        for (int a = 0; a < 3; ++a) {
            origin[a] = bbox.min()[a] - pad;
            dims[a] = bbox.max()[a] - bbox.min()[a] + 1 + 2 * pad;
        }
    }
    const double n = double(dims[0]) * dims[1] * dims[2];
    std::ostringstream what;
    what << "the " << (radius ? "gaussian" : "binary") << " normal field of grid \"" << grid.gridName() << "\" ("
         << dims[0] << "x" << dims[1] << "x" << dims[2] << " voxels)";
    checkMemoryBudget(n * sizeof(float) * (radius ? 2.0 : 1.0), what.str());
    std::vector<float> v(size_t(n), 0.0f);
    const size_t sx = 1, sy = size_t(dims[0]), sz = size_t(dims[0]) * dims[1];
    auto forZ = [&](auto&& body) {
        if (threaded)
            tbb::parallel_for(tbb::blocked_range<int>(0, dims[2]), [&](const tbb::blocked_range<int>& r) {
                for (int k = r.begin(); k != r.end(); ++k) body(k);
            });
        else
            for (int k = 0; k < dims[2]; ++k) body(k);
    };
    if (!bbox.empty()) {
        forZ([&](int k) {
            auto acc = grid.getAccessor();
            for (int j = 0; j < dims[1]; ++j)
                for (int i = 0; i < dims[0]; ++i)
                    v[i * sx + j * sy + k * sz] =
                        float(acc.getValue(nanovdb::Coord(origin[0] + i, origin[1] + j, origin[2] + k))) < 0.0f ? 1.0f : 0.0f;
        });
    }
    if (radius > 0 && !bbox.empty()) {
        const double sigma = radius / 3.0; // support spans +-3 sigma
        std::vector<double> w(2 * radius + 1);
        double sum = 0.0;
        for (int i = -radius; i <= radius; ++i) sum += w[i + radius] = std::exp(-0.5 * i * i / (sigma * sigma));
        for (double& x : w) x /= sum;
        std::vector<float> tmp(v.size());
        // Separable passes x, y, z; outside the block the mask is 0.
        for (int axis = 0; axis < 3; ++axis) {
            const size_t stride = axis == 0 ? sx : axis == 1 ? sy : sz;
            const int len = dims[axis];
            forZ([&](int k) {
                for (int j = 0; j < dims[1]; ++j)
                    for (int i = 0; i < dims[0]; ++i) {
                        const int pos = axis == 0 ? i : axis == 1 ? j : k;
                        const size_t base = i * sx + j * sy + k * sz;
                        double acc = 0.0;
                        for (int o = -radius; o <= radius; ++o) {
                            const int q = pos + o;
                            if (q < 0 || q >= len) continue;
                            acc += w[o + radius] * v[base + (long(o) * long(stride))];
                        }
                        tmp[base] = float(acc);
                    }
            });
            v.swap(tmp);
        }
    }
    return std::make_shared<NormalField>(origin, dims, std::move(v));
}

} // namespace

NormalField::NormalField(std::array<int, 3> origin, std::array<int, 3> dims, std::vector<float> values)
    : mOrigin(origin), mDims(dims), mValues(std::move(values)) {}

double NormalField::at(int i, int j, int k) const {
    i -= mOrigin[0];
    j -= mOrigin[1];
    k -= mOrigin[2];
    if (i < 0 || j < 0 || k < 0 || i >= mDims[0] || j >= mDims[1] || k >= mDims[2]) return 0.0;
    return mValues[size_t(i) + size_t(mDims[0]) * (size_t(j) + size_t(mDims[1]) * size_t(k))];
}

double NormalField::sample(const Vec3d& p) const {
    const double fx = std::floor(p[0]), fy = std::floor(p[1]), fz = std::floor(p[2]);
    const int i = int(fx), j = int(fy), k = int(fz);
    double c[8];
    for (int n = 0; n < 8; ++n) c[n] = at(i + ((n >> 2) & 1), j + ((n >> 1) & 1), k + (n & 1));
    return detail::trilinear(c, p[0] - fx, p[1] - fy, p[2] - fz);
}

Vec3d NormalField::outward(const Vec3d& p) const {
    Vec3d g;
    for (int a = 0; a < 3; ++a) {
        Vec3d q = p;
        q[a] += 1.0;
        const double fp = sample(q);
        q[a] -= 2.0;
        g[a] = -(fp - sample(q)) * 0.5; // mask is 1 inside: outward is minus the gradient
    }
    return g;
}

std::shared_ptr<const NormalField> buildNormalField(const NanoHandle& h, const NormalsSpec& spec, bool threaded) {
    if (spec.kind == NormalsSpec::Kind::Distance) return nullptr;
    switch (nanoEncoding(h)) {
    case Encoding::Float: return build(*h.grid<float>(), spec, threaded);
    case Encoding::Fp16: return build(*h.grid<nanovdb::Fp16>(), spec, threaded);
    case Encoding::Fp8: return build(*h.grid<nanovdb::Fp8>(), spec, threaded);
    default: break;
    }
    throw UserError("unsupported grid encoding for a normal field");
}

} // namespace dmap
