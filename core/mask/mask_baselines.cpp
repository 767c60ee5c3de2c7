#include "core/mask/mask_baselines.h"

#include "core/base/errors.h"

#include <openvdb/tools/Interpolation.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

namespace dmap {
namespace {

template <typename F>
void forRange(size_t n, bool threaded, F&& f, size_t grain = 1) {
    if (threaded && n > 1)
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, grain),
                          [&](const tbb::blocked_range<size_t>& r) { for (size_t i = r.begin(); i != r.end(); ++i) f(i); });
    else
        for (size_t i = 0; i < n; ++i) f(i);
}

/// Squared distance transform of one line (Felzenszwalb & Huttenlocher 2012): out[q] =
/// min_p (s^2 (q-p)^2 + f[p]) for samples `step` apart in `data`.
void edtLine(float* data, size_t n, size_t stride, double s, std::vector<double>& f, std::vector<double>& d,
             std::vector<int>& v, std::vector<double>& z) {
    constexpr double kInf = 1e30;
    f.resize(n);
    d.resize(n);
    v.resize(n);
    z.resize(n + 1);
    for (size_t i = 0; i < n; ++i) f[i] = data[i * stride];
    const double s2 = s * s;
    int k = 0;
    v[0] = 0;
    z[0] = -kInf;
    z[1] = kInf;
    for (int q = 1; q < int(n); ++q) {
        double sq;
        while (true) {
            const int p = v[size_t(k)];
            sq = ((f[size_t(q)] + s2 * q * q) - (f[size_t(p)] + s2 * p * p)) / (2.0 * s2 * (q - p));
            if (sq <= z[size_t(k)] && k > 0) --k;
            else break;
        }
        if (sq <= z[size_t(k)]) { // k == 0 and the new parabola wins everywhere
            v[0] = q;
            z[1] = kInf;
            continue;
        }
        ++k;
        v[size_t(k)] = q;
        z[size_t(k)] = sq;
        z[size_t(k) + 1] = kInf;
    }
    k = 0;
    for (int q = 0; q < int(n); ++q) {
        while (z[size_t(k) + 1] < q) ++k;
        const int p = v[size_t(k)];
        d[size_t(q)] = s2 * double(q - p) * double(q - p) + f[size_t(p)];
    }
    for (size_t i = 0; i < n; ++i) data[i * stride] = float(std::min(d[i], 1e30));
}

/// Exact squared EDT in place on a dense array dims (x fastest), spacing per axis.
void edt3(std::vector<float>& a, const std::array<int, 3>& n, const Vec3d& sp, bool threaded) {
    const size_t nx = size_t(n[0]), ny = size_t(n[1]), nz = size_t(n[2]);
    for (int axis = 0; axis < 3; ++axis) {
        const size_t len = size_t(n[size_t(axis)]);
        const size_t stride = axis == 0 ? 1 : axis == 1 ? nx : nx * ny;
        const size_t lines = nx * ny * nz / len;
        forRange(lines, threaded, [&](size_t l) {
            thread_local std::vector<double> f, d, z;
            thread_local std::vector<int> v;
            size_t base;
            if (axis == 0) base = l * nx;
            else if (axis == 1) base = (l / nx) * nx * ny + (l % nx);
            else base = l;
            edtLine(a.data() + base, len, stride, sp[axis], f, d, v, z);
        }, 64);
    }
}

} // namespace

BinaryMask voxelizeShape(const AnalyticSdf& sdf, const Vec3d& sp, int pad) {
    const BBoxd b = sdf.bounds();
    BinaryMask m;
    m.spacing = sp;
    for (int a = 0; a < 3; ++a) {
        const int lo = int(std::floor(b.min()[a] / sp[a])) - pad;
        const int hi = int(std::ceil(b.max()[a] / sp[a])) + pad;
        m.offset[size_t(a)] = lo;
        m.dims[size_t(a)] = hi - lo + 1;
    }
    checkMemoryBudget(double(m.dims[0]) * m.dims[1] * m.dims[2], "voxelizing " + sdf.describe());
    m.inside.assign(size_t(m.dims[0]) * m.dims[1] * m.dims[2], 0);
    forRange(size_t(m.dims[2]), true, [&](size_t k) {
        for (int j = 0; j < m.dims[1]; ++j)
            for (int i = 0; i < m.dims[0]; ++i)
                m.inside[m.index(i, j, int(k))] = sdf.distance(m.position(i, j, double(k))) < 0.0;
    });
    return m;
}

std::vector<float> gaussianSmooth(const BinaryMask& m, double sigma, bool threaded) {
    if (!(sigma > 0)) throw UserError("gaussian smoothing: sigma must be > 0 voxels");
    const int R = int(std::ceil(kGaussianRadiusSigmas * sigma));
    std::vector<double> w(size_t(2 * R + 1));
    double sum = 0;
    for (int i = -R; i <= R; ++i) sum += w[size_t(i + R)] = std::exp(-0.5 * i * i / (sigma * sigma));
    for (double& x : w) x /= sum;
    const size_t nx = size_t(m.dims[0]), ny = size_t(m.dims[1]), nz = size_t(m.dims[2]);
    std::vector<float> a(m.inside.begin(), m.inside.end()), b(a.size());
    for (int axis = 0; axis < 3; ++axis) {
        const size_t len = size_t(m.dims[size_t(axis)]);
        const size_t stride = axis == 0 ? 1 : axis == 1 ? nx : nx * ny;
        const size_t lines = nx * ny * nz / len;
        forRange(lines, threaded, [&](size_t l) {
            size_t base;
            if (axis == 0) base = l * nx;
            else if (axis == 1) base = (l / nx) * nx * ny + (l % nx);
            else base = l;
            for (int q = 0; q < int(len); ++q) {
                double s = 0;
                for (int t = std::max(-R, -q); t <= R && q + t < int(len); ++t)
                    s += w[size_t(t + R)] * a[base + size_t(q + t) * stride];
                b[base + size_t(q) * stride] = float(s);
            }
        }, 64);
        std::swap(a, b);
    }
    return a;
}

std::vector<float> signedEdt(const BinaryMask& m, bool threaded) {
    // Padded by one outside layer so inside voxels at the border see the outside.
    const std::array<int, 3> P{m.dims[0] + 2, m.dims[1] + 2, m.dims[2] + 2};
    const size_t total = size_t(P[0]) * P[1] * P[2];
    checkMemoryBudget(double(total) * 8.0 + double(m.inside.size()) * 4.0, "the distance transform of the mask");
    constexpr float kInf = 1e30f;
    std::vector<float> toIn(total), toOut(total);
    auto pidx = [&](int i, int j, int k) { return (size_t(k + 1) * P[1] + size_t(j + 1)) * P[0] + size_t(i + 1); };
    for (int k = -1; k <= m.dims[2]; ++k)
        for (int j = -1; j <= m.dims[1]; ++j)
            for (int i = -1; i <= m.dims[0]; ++i) {
                const bool in = m.at(i, j, k);
                toIn[pidx(i, j, k)] = in ? 0.0f : kInf;
                toOut[pidx(i, j, k)] = in ? kInf : 0.0f;
            }
    edt3(toIn, P, m.spacing, threaded);
    edt3(toOut, P, m.spacing, threaded);
    const double half = 0.5 * std::min(m.spacing[0], std::min(m.spacing[1], m.spacing[2]));
    std::vector<float> out(m.inside.size());
    forRange(size_t(m.dims[2]), threaded, [&](size_t kk) {
        const int k = int(kk);
        for (int j = 0; j < m.dims[1]; ++j)
            for (int i = 0; i < m.dims[0]; ++i) {
                const size_t p = pidx(i, j, k);
                out[m.index(i, j, k)] = m.inside[m.index(i, j, k)] ? -float(std::sqrt(double(toOut[p])) - half)
                                                                   : float(std::sqrt(double(toIn[p])) - half);
            }
    });
    return out;
}

openvdb::FloatGrid::Ptr sampleLatticeBand(const BinaryMask& m, const MaskFrame& frame, const std::vector<float>& field,
                                          float outside, double vs, double halfWidth, bool threaded) {
    using LeafT = openvdb::FloatTree::LeafNodeType;
    const double band = halfWidth * vs;
    const float background = float(band);
    auto grid = openvdb::FloatGrid::create(background);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(vs));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    const Mat3d inv = frame.linear.inverse();
    auto value = [&](int i, int j, int k) -> double {
        if (i < 0 || j < 0 || k < 0 || i >= m.dims[0] || j >= m.dims[1] || k >= m.dims[2]) return outside;
        return field[m.index(i, j, k)];
    };
    auto sample = [&](const Vec3d& world) {
        const Vec3d local = inv * (world - frame.translation);
        double g[3];
        int i0[3];
        double t[3];
        for (int a = 0; a < 3; ++a) {
            g[a] = local[a] / m.spacing[a] - m.offset[size_t(a)];
            const double f = std::floor(g[a]);
            if (!(std::abs(f) < 1e9)) return double(outside);
            i0[a] = int(f);
            t[a] = g[a] - f;
        }
        double r = 0;
        for (int c = 0; c < 8; ++c) {
            const int dx = c & 1, dy = c >> 1 & 1, dz = c >> 2 & 1;
            const double wgt = (dx ? t[0] : 1 - t[0]) * (dy ? t[1] : 1 - t[1]) * (dz ? t[2] : 1 - t[2]);
            if (wgt != 0) r += wgt * value(i0[0] + dx, i0[1] + dy, i0[2] + dz);
        }
        return r;
    };
    // Index box of the lattice in the grid.
    openvdb::Vec3d lo(1e300), hi(-1e300);
    for (int c = 0; c < 8; ++c) {
        const Vec3d local = m.position((c & 1) ? m.dims[0] : -1, (c >> 1 & 1) ? m.dims[1] : -1, (c >> 2 & 1) ? m.dims[2] : -1);
        const Vec3d w = frame.toWorld(local);
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], w[a] / vs);
            hi[a] = std::max(hi[a], w[a] / vs);
        }
    }
    const int pad = int(std::ceil(halfWidth)) + 1;
    openvdb::Coord clo, chi;
    for (int a = 0; a < 3; ++a) {
        clo[a] = (int(std::floor(lo[a])) - pad) & ~7;
        chi[a] = int(std::ceil(hi[a])) + pad;
    }
    checkMemoryBudget(double(chi[0] - clo[0]) * (chi[1] - clo[1]) * (chi[2] - clo[2]) * 0.1 + 1e6,
                      "sampling the mask's distance field");
    std::vector<openvdb::Coord> blocks;
    for (int x = clo[0]; x <= chi[0]; x += 8)
        for (int y = clo[1]; y <= chi[1]; y += 8)
            for (int z = clo[2]; z <= chi[2]; z += 8) blocks.emplace_back(x, y, z);
    // Trilinear interpolation of a 1-Lipschitz lattice field is at most sqrt(3)-Lipschitz.
    const double reach = std::sqrt(3.0) * std::sqrt(3.0) * 3.5 * vs;
    std::vector<std::unique_ptr<LeafT>> leaves(blocks.size());
    std::vector<uint8_t> tile(blocks.size(), 0);
    forRange(blocks.size(), threaded, [&](size_t n) {
        const openvdb::Coord o = blocks[n];
        const double dc = sample(Vec3d((o.x() + 3.5) * vs, (o.y() + 3.5) * vs, (o.z() + 3.5) * vs));
        if (dc - reach >= band) return;
        if (dc + reach <= -band) {
            tile[n] = 1;
            return;
        }
        auto leaf = std::make_unique<LeafT>(o, background, false);
        int active = 0, neg = 0;
        for (openvdb::Index i = 0; i < LeafT::NUM_VOXELS; ++i) {
            const openvdb::Coord ijk = LeafT::offsetToLocalCoord(i) + o;
            const double d = sample(Vec3d(ijk.x() * vs, ijk.y() * vs, ijk.z() * vs));
            if (d < 0) ++neg;
            if (std::abs(d) < band) {
                leaf->setValueOn(i, float(d));
                ++active;
            } else if (d < 0) {
                leaf->setValueOff(i, -background);
            }
        }
        if (active) leaves[n] = std::move(leaf);
        else if (neg == int(LeafT::NUM_VOXELS)) tile[n] = 1;
        else if (neg) leaves[n] = std::move(leaf);
    }, 16);
    auto& tree = grid->tree();
    for (size_t n = 0; n < blocks.size(); ++n) {
        if (tile[n]) tree.addTile(1, blocks[n], -background, false);
        else if (leaves[n]) tree.addLeaf(leaves[n].release());
    }
    tree.prune();
    return grid;
}

SurfaceError surfaceError(const openvdb::FloatGrid& grid, const ExactDistance& exact) {
    using LeafT = openvdb::FloatTree::LeafNodeType;
    std::vector<const LeafT*> leaves;
    for (auto it = grid.tree().cbeginLeaf(); it; ++it) leaves.push_back(&*it);
    std::vector<ErrorPartial> parts(leaves.size());
    const auto& xf = grid.transform();
    forRange(leaves.size(), true, [&](size_t l) {
        auto acc = grid.getConstAccessor();
        ErrorPartial p;
        for (auto it = leaves[l]->cbeginValueOn(); it; ++it) {
            const openvdb::Coord c = it.getCoord();
            const double v = *it;
            for (int a = 0; a < 3; ++a) {
                openvdb::Coord c2 = c;
                c2[a] += 1;
                if (!acc.isValueOn(c2)) continue;
                const double w = acc.getValue(c2);
                if ((v < 0) == (w < 0)) continue;
                const double t = v / (v - w);
                openvdb::Vec3d idx(c.x(), c.y(), c.z());
                idx[a] += t;
                p.add(std::abs(exact(xf.indexToWorld(idx))));
            }
        }
        parts[l] = p;
    });
    const ErrorStats s = combinePartials(parts); // world units here
    return {s.meanAbsVoxels, s.maxAbsVoxels, s.samples};
}

SurfaceError meshError(const TriangleMesh& mesh, const ExactDistance& exact) {
    ErrorPartial e;
    for (const auto& p : mesh.points) e.add(std::abs(exact(p)));
    for (const auto& t : mesh.triangles)
        e.add(std::abs(exact((mesh.points[t[0]] + mesh.points[t[1]] + mesh.points[t[2]]) / 3.0)));
    const ErrorStats s = combinePartials({e}); // world units here
    return {s.meanAbsVoxels, s.maxAbsVoxels, s.samples};
}

SignAgreement signAgreement(const openvdb::FloatGrid& grid, const BinaryMask& m, const MaskFrame& frame, bool threaded) {
    const int nz = m.dims[2] + 2, W = m.dims[0] + 4; // rows padded to i = -2 .. dims0 + 1
    // Grid index position of voxel (i, j, k): affine in (i, j, k) when the grid's map is
    // linear (always, for dmap's uniform voxels), else per voxel through the transform.
    const openvdb::math::Transform& xf = grid.transform();
    auto toIndex = [&](double i, double j, double k) { return xf.worldToIndex(openvdb::Vec3d(frame.toWorld(m.position(i, j, k)))); };
    const bool affine = xf.isLinear();
    const openvdb::Vec3d p0 = toIndex(0, 0, 0), di = toIndex(1, 0, 0) - p0, dj = toIndex(0, 1, 0) - p0, dk = toIndex(0, 0, 1) - p0;
    std::vector<uint64_t> bad(size_t(nz), 0), total(size_t(nz), 0), edgeBad(size_t(nz), 0), edgeTotal(size_t(nz), 0);
    auto set = [&](int i, int j, int k) {
        return i >= 0 && j >= 0 && k >= 0 && i < m.dims[0] && j < m.dims[1] && k < m.dims[2] && m.inside[m.index(i, j, k)];
    };
    // A centre (inside the dims or one beyond) with a 6-neighbour of the other class.
    auto boundary = [&](int i, int j, int k, bool in) {
        return set(i - 1, j, k) != in || set(i + 1, j, k) != in || set(i, j - 1, k) != in || set(i, j + 1, k) != in ||
               set(i, j, k - 1) != in || set(i, j, k + 1) != in;
    };
    forRange(size_t(nz), threaded, [&](size_t s) {
        const int k = int(s) - 1;
        auto acc = grid.getConstAccessor();
        std::vector<uint8_t> rowAny(static_cast<size_t>(W)), rowAll(static_cast<size_t>(W));
        uint64_t b = 0, t = 0, eb = 0, et = 0;
        for (int j = -1; j <= m.dims[1]; ++j) {
            // A centre whose 3x3x3 neighbourhood mixes inside and outside is a corner of a
            // surface cube and may lie close to the surface: sample it trilinearly. Any other
            // centre is at least one spacing from the surface, so the nearest grid value has
            // its sign. any / all: OR / AND of the 3x3 rows (j +- 1, k +- 1) at each i.
            std::fill(rowAny.begin(), rowAny.end(), uint8_t(0));
            std::fill(rowAll.begin(), rowAll.end(), uint8_t(0));
            bool first = true;
            for (int dk2 = -1; dk2 <= 1; ++dk2)
                for (int dj2 = -1; dj2 <= 1; ++dj2) {
                    const int y = j + dj2, z = k + dk2;
                    if (y < 0 || z < 0 || y >= m.dims[1] || z >= m.dims[2]) {
                        std::fill(rowAll.begin(), rowAll.end(), uint8_t(0));
                        first = false;
                        continue;
                    }
                    const uint8_t* row = &m.inside[m.index(0, y, z)];
                    for (int i = 0; i < m.dims[0]; ++i) {
                        const uint8_t v = row[i] != 0;
                        rowAny[size_t(i + 2)] |= v;
                        rowAll[size_t(i + 2)] = first ? v : uint8_t(rowAll[size_t(i + 2)] & v);
                    }
                    first = false;
                }
            const uint8_t* row = (j >= 0 && j < m.dims[1] && k >= 0 && k < m.dims[2]) ? &m.inside[m.index(0, j, k)] : nullptr;
            for (int i = -1; i <= m.dims[0]; ++i) {
                const bool in = row && i >= 0 && i < m.dims[0] && row[i];
                const size_t c = size_t(i + 2);
                const bool near = (rowAny[c - 1] | rowAny[c] | rowAny[c + 1]) && !(rowAll[c - 1] & rowAll[c] & rowAll[c + 1]);
                const openvdb::Vec3d x = affine ? p0 + di * double(i) + dj * double(j) + dk * double(k) : toIndex(i, j, k);
                double v;
                if (near) {
                    v = openvdb::tools::BoxSampler::sample(acc, x);
                } else {
                    v = acc.getValue(openvdb::Coord(int(std::floor(x[0] + 0.5)), int(std::floor(x[1] + 0.5)),
                                                    int(std::floor(x[2] + 0.5))));
                }
                ++t;
                const bool wrong = in ? !(v < 0) : !(v > 0);
                b += wrong;
                if (near && boundary(i, j, k, in)) { // boundary centres are near ones
                    ++et;
                    eb += wrong;
                }
            }
        }
        bad[s] = b;
        total[s] = t;
        edgeBad[s] = eb;
        edgeTotal[s] = et;
    });
    uint64_t B = 0, T = 0;
    SignAgreement r;
    for (size_t s = 0; s < bad.size(); ++s) {
        B += bad[s];
        T += total[s];
        r.boundaryWrong += edgeBad[s];
        r.boundaryVoxels += edgeTotal[s];
    }
    r.all = T ? 1.0 - double(B) / double(T) : 1.0;
    r.boundary = r.boundaryVoxels ? 1.0 - double(r.boundaryWrong) / double(r.boundaryVoxels) : 1.0;
    return r;
}

SignRepair repairBoundarySigns(openvdb::FloatGrid& grid, const BinaryMask& m, const MaskFrame& frame, double margin,
                               int maxPasses) {
    const openvdb::math::Transform& xf = grid.transform();
    auto set = [&](int i, int j, int k) {
        return i >= 0 && j >= 0 && k >= 0 && i < m.dims[0] && j < m.dims[1] && k < m.dims[2] && m.inside[m.index(i, j, k)];
    };
    // The centres a wrong sign can reach: those with a 26-neighbour of the other
    // class (signAgreement's boundary centres, 6-neighbours, among them), with their
    // grid index positions.
    struct Centre {
        openvdb::Vec3d x;
        bool in;
    };
    // Mixed 3x3x3 neighbourhoods: the max and min of the mask over them (separable
    // passes over the mask padded by two voxels of outside) differ.
    const int P[3] = {m.dims[0] + 4, m.dims[1] + 4, m.dims[2] + 4};
    auto at = [&](int i, int j, int k) { return (size_t(k + 2) * P[1] + size_t(j + 2)) * P[0] + size_t(i + 2); };
    // One byte per voxel: bit 0 the max, bit 1 the min, each pass in place along one
    // axis with the previous original value carried (2 bytes of state, not a copy).
    std::vector<uint8_t> mm(size_t(P[0]) * P[1] * P[2], 0);
    for (int k = 0; k < m.dims[2]; ++k)
        for (int j = 0; j < m.dims[1]; ++j)
            for (int i = 0; i < m.dims[0]; ++i) mm[at(i, j, k)] = m.inside[m.index(i, j, k)] ? 3 : 0;
    const size_t stride[3] = {1, size_t(P[0]), size_t(P[0]) * P[1]};
    const size_t len[3] = {size_t(P[0]), size_t(P[1]), size_t(P[2])};
    for (int a = 0; a < 3; ++a) {
        const size_t s = stride[a], L = len[a];
        for (size_t base = 0; base < mm.size(); ++base) {
            if ((base / s) % L != 0) continue; // the first voxel of each line along a
            uint8_t prev = mm[base];
            for (size_t t = 1; t + 1 < L; ++t) {
                const size_t n = base + t * s;
                const uint8_t cur = mm[n], next = mm[n + s];
                mm[n] = uint8_t(((prev | cur | next) & 1) | ((prev & cur & next) & 2));
                prev = cur;
            }
        }
    }
    auto mixed = [&](int i, int j, int k) { const uint8_t v = mm[at(i, j, k)]; return (v & 1) != (v >> 1 & 1); };
    std::vector<Centre> centres;
    for (int k = -1; k <= m.dims[2]; ++k)
        for (int j = -1; j <= m.dims[1]; ++j)
            for (int i = -1; i <= m.dims[0]; ++i)
                if (mixed(i, j, k))
                    centres.push_back({xf.worldToIndex(openvdb::Vec3d(frame.toWorld(m.position(i, j, k)))), set(i, j, k)});
    SignRepair r;
    r.centres = centres.size();
    const float bg = grid.background();
    auto acc = grid.getAccessor();
    std::vector<openvdb::Coord> changed;
    for (int pass = 0; pass < maxPasses; ++pass) {
        uint64_t wrong = 0;
        for (const Centre& c : centres) {
            const double v = openvdb::tools::BoxSampler::sample(acc, c.x);
            // in: want v <= -margin; out: want v >= margin.
            const double d = c.in ? v + margin : margin - v; // > 0: how far it is short
            if (!(d > 0.0)) continue;
            ++wrong;
            const openvdb::Coord o(int(std::floor(c.x[0])), int(std::floor(c.x[1])), int(std::floor(c.x[2])));
            const openvdb::Vec3d f = c.x - openvdb::Vec3d(o.x(), o.y(), o.z());
            double w[8], s2 = 0.0;
            for (int n = 0; n < 8; ++n) {
                w[n] = (n & 1 ? f[0] : 1 - f[0]) * (n & 2 ? f[1] : 1 - f[1]) * (n & 4 ? f[2] : 1 - f[2]);
                s2 += w[n] * w[n];
            }
            // The least change (in the 2-norm) of the 8 values that moves v by d, plus a
            // hair so that float rounding cannot leave it just short.
            const double step = (d + 1e-6 * margin) / s2 * (c.in ? -1.0 : 1.0);
            for (int n = 0; n < 8; ++n) {
                if (w[n] == 0.0) continue;
                const openvdb::Coord q = o.offsetBy(n & 1, (n >> 1) & 1, (n >> 2) & 1);
                // Strictly inside +-background: an active voxel has |d| < background.
                const double lim = double(bg) * (1.0 - 1e-6);
                const double nv = std::clamp(double(acc.getValue(q)) + step * w[n], -lim, lim);
                acc.setValueOn(q, float(nv));
                changed.push_back(q);
            }
        }
        if (pass == 0) r.wrong = wrong;
        r.passes = pass + 1;
        r.left = wrong;
        if (wrong == 0) break;
    }
    if (r.left > 0) { // the last pass changed values: count what is still short
        r.left = 0;
        for (const Centre& c : centres) {
            const double v = openvdb::tools::BoxSampler::sample(acc, c.x);
            r.left += c.in ? !(v < 0) : !(v > 0);
        }
    }
    std::sort(changed.begin(), changed.end());
    r.voxelsChanged = uint64_t(std::unique(changed.begin(), changed.end()) - changed.begin());
    return r;
}

MethodChoice chooseMaskMethod(const BinaryMask& mask) {
    MethodChoice c;
    const Vec3d& s = mask.spacing;
    const double lo = std::min(s[0], std::min(s[1], s[2])), hi = std::max(s[0], std::max(s[1], s[2]));
    c.anisotropy = hi / lo;
    const double volume = double(mask.countInside()) * s[0] * s[1] * s[2];
    c.radiusSlices = std::cbrt(3.0 * volume / (4.0 * M_PI)) / hi;
    char buf[200];
    if (c.anisotropy < kAutoAnisotropy) {
        c.method = "cesn";
        std::snprintf(buf, sizeof buf, "spacing anisotropy %.3g < %.3g: cesn", c.anisotropy, kAutoAnisotropy);
    } else {
        c.method = c.radiusSlices >= kAutoEdtSlices ? "edt" : c.radiusSlices >= kAutoCesnSlices ? "cesn" : "crossings";
        std::snprintf(buf, sizeof buf, "spacing anisotropy %.3g >= %.3g, size %.3g slices (radius of the mask's volume over the "
                      "largest spacing; edt >= %.3g, cesn >= %.3g, else crossings): %s",
                      c.anisotropy, kAutoAnisotropy, c.radiusSlices, kAutoEdtSlices, kAutoCesnSlices, c.method.c_str());
    }
    c.rule = buf;
    return c;
}

} // namespace dmap
