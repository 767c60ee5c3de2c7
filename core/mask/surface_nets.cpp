#include "core/mask/surface_nets.h"

#include "core/base/errors.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

namespace dmap {
namespace {

// Corner b of a cube sits at offset (b & 1, (b >> 1) & 1, (b >> 2) & 1) from its min corner.
inline std::array<int, 3> cornerOffset(int b) { return {b & 1, (b >> 1) & 1, (b >> 2) & 1}; }

/// For each of the 256 cube configurations: the component (0..3) of every inside corner
/// (corners connected along cube edges), -1 for outside corners, and the component count.
struct ComponentTable {
    std::array<std::array<int8_t, 8>, 256> comp{};
    std::array<uint8_t, 256> count{};
    ComponentTable() {
        for (int cfg = 0; cfg < 256; ++cfg) {
            std::array<int8_t, 8>& c = comp[size_t(cfg)];
            c.fill(-1);
            int n = 0;
            for (int s = 0; s < 8; ++s) {
                if (!(cfg >> s & 1) || c[size_t(s)] >= 0) continue;
                // flood along cube edges (corners differing in one bit)
                int stack[8], top = 0;
                stack[top++] = s;
                c[size_t(s)] = int8_t(n);
                while (top) {
                    const int p = stack[--top];
                    for (int bit = 1; bit < 8; bit <<= 1) {
                        const int q = p ^ bit;
                        if ((cfg >> q & 1) && c[size_t(q)] < 0) {
                            c[size_t(q)] = int8_t(n);
                            stack[top++] = q;
                        }
                    }
                }
                ++n;
            }
            count[size_t(cfg)] = uint8_t(n);
        }
    }
};
const ComponentTable& components() {
    static const ComponentTable t;
    return t;
}

/// The dense cube lattice: cube (cx, cy, cz), each in [-1, dims-1], covers voxels c .. c+1.
struct CubeIndex {
    std::array<int, 3> n; // cubes per axis = dims + 1
    explicit CubeIndex(const BinaryMask& m) : n{m.dims[0] + 1, m.dims[1] + 1, m.dims[2] + 1} {}
    size_t size() const { return size_t(n[0]) * n[1] * n[2]; }
    size_t operator()(int cx, int cy, int cz) const {
        return (size_t(cz + 1) * n[1] + size_t(cy + 1)) * n[0] + size_t(cx + 1);
    }
    size_t operator()(const std::array<int, 3>& c) const { return (*this)(c[0], c[1], c[2]); }
};

inline int cubeConfig(const BinaryMask& m, int cx, int cy, int cz) {
    int cfg = 0;
    for (int b = 0; b < 8; ++b)
        if (m.at(cx + (b & 1), cy + (b >> 1 & 1), cz + (b >> 2 & 1))) cfg |= 1 << b;
    return cfg;
}
inline int cubeConfig(const BinaryMask& m, const std::array<int, 3>& c) { return cubeConfig(m, c[0], c[1], c[2]); }

/// Corner bit of voxel v in the cube with min corner c (v must be a corner).
inline int cornerBit(const std::array<int, 3>& v, const std::array<int, 3>& c) {
    return (v[0] - c[0]) | (v[1] - c[1]) << 1 | (v[2] - c[2]) << 2;
}

template <typename F>
void forRange(size_t n, bool threaded, F&& f, size_t grain = 256) {
    if (threaded && n > grain)
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, grain),
                          [&](const tbb::blocked_range<size_t>& r) { for (size_t i = r.begin(); i != r.end(); ++i) f(i); });
    else
        for (size_t i = 0; i < n; ++i) f(i);
}

/// Largest number of links of a node: 6 faces, at most 2 sheets crossing a face.
constexpr int kMaxLinks = 12;

struct Bounds {
    Vec3d lo, hi;
};
inline Bounds nodeBounds(const BinaryMask& m, const std::array<int, 3>& c) {
    return {m.position(c[0] + kCubeMargin, c[1] + kCubeMargin, c[2] + kCubeMargin),
            m.position(c[0] + 1 - kCubeMargin, c[1] + 1 - kCubeMargin, c[2] + 1 - kCubeMargin)};
}
inline Vec3d clampTo(const Vec3d& p, const Bounds& b) {
    return Vec3d(std::clamp(p[0], b.lo[0], b.hi[0]), std::clamp(p[1], b.lo[1], b.hi[1]),
                 std::clamp(p[2], b.lo[2], b.hi[2]));
}

/// Deterministic sum of per-node terms (fixed order, independent of threads).
double orderedSum(const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += x;
    return s;
}

} // namespace

const char* toString(NetMethod m) {
    switch (m) {
    case NetMethod::Naive: return "naive";
    case NetMethod::Crossings: return "crossings";
    case NetMethod::Paper: return "cesn-paper";
    case NetMethod::Cesn: return "cesn";
    }
    return "?";
}

uint64_t BinaryMask::countInside() const {
    uint64_t n = 0;
    for (uint8_t v : inside) n += v != 0;
    return n;
}

namespace {

/// A mixed cube of a cube row: its x and its configuration.
struct MixedCube {
    int32_t cx;
    uint8_t cfg;
};

/// Pass 1's result per cube slab s (cz = s - 1): the mixed cubes of every row (cy, cz),
/// sorted by cx, where each row starts, and the slab's node and quad counts.
struct SlabScan {
    std::vector<std::vector<MixedCube>> mixed;
    std::vector<std::vector<uint32_t>> rowStart;
    std::vector<uint64_t> nodes, quads;
};

/// First node, quad and mixed cube of every slab in the flat arrays (prefix sums of a
/// SlabScan; one entry more than slabs).
struct SlabStarts {
    std::vector<uint64_t> node, quad, mixed;
};

/// The mixed cubes of the lattice, flat in row order, each with its first node; the cubes
/// of row r = (cz + 1) * ny + (cy + 1) are [rowStart[r], rowStart[r + 1]), sorted by cx.
struct MixedIndex {
    const ComponentTable* T = nullptr;
    size_t ny = 0; // rows per slab
    std::vector<int32_t> cx;
    std::vector<uint8_t> cfg;
    std::vector<uint32_t> node, rowStart;

    /// The mixed-cube index of cube c (which must be mixed).
    size_t find(const std::array<int, 3>& c) const {
        const size_t r = size_t(c[2] + 1) * ny + size_t(c[1] + 1);
        const auto b = cx.begin() + rowStart[r], e = cx.begin() + rowStart[r + 1];
        const auto it = std::lower_bound(b, e, c[0]);
        if (it == e || *it != c[0]) throw std::logic_error("surface net: a cube next to a mixed edge is not mixed");
        return size_t(it - cx.begin());
    }
    /// The node of cube c whose sheet holds the inside voxel v (a corner of c).
    uint32_t nodeOf(const std::array<int, 3>& c, const std::array<int, 3>& v) const {
        const size_t m = find(c);
        return uint32_t(node[m] + T->comp[cfg[m]][size_t(cornerBit(v, c))]);
    }
};

/// Pass 1, per cube slab: the mixed cubes of every row with their configuration, and
/// how many nodes and quads (mixed edges leaving corner 0 along +x, +y, +z) they hold.
SlabScan scanMixedCubes(const BinaryMask& mask, bool threaded) {
    const ComponentTable& T = components();
    const int nx = mask.dims[0] + 1, ny = mask.dims[1] + 1, nz = mask.dims[2] + 1;
    SlabScan scan;
    scan.mixed.resize(static_cast<size_t>(nz));
    scan.rowStart.resize(static_cast<size_t>(nz));
    scan.nodes.assign(size_t(nz), 0);
    scan.quads.assign(size_t(nz), 0);
    forRange(size_t(nz), threaded, [&](size_t s) {
        const int cz = int(s) - 1;
        std::vector<uint8_t> col(size_t(nx) + 1, 0); // col[x + 1]: corner bits 0, 2, 4, 6 of voxel column x
        auto& out = scan.mixed[s];
        auto& rs = scan.rowStart[s];
        rs.resize(size_t(ny) + 1);
        uint64_t nodes = 0, quads = 0;
        auto row = [&](int y, int z) -> const uint8_t* {
            if (y < 0 || z < 0 || y >= mask.dims[1] || z >= mask.dims[2]) return nullptr;
            return &mask.inside[mask.index(0, y, z)];
        };
        for (int cy = -1; cy < mask.dims[1]; ++cy) {
            rs[size_t(cy + 1)] = uint32_t(out.size());
            const uint8_t* r[4] = {row(cy, cz), row(cy + 1, cz), row(cy, cz + 1), row(cy + 1, cz + 1)};
            if (!r[0] && !r[1] && !r[2] && !r[3]) continue;
            for (int x = 0; x < mask.dims[0]; ++x) {
                int c = 0;
                for (int q = 0; q < 4; ++q)
                    if (r[q] && r[q][x]) c |= 1 << (2 * q);
                col[size_t(x) + 1] = uint8_t(c);
            }
            for (int cx = -1; cx < mask.dims[0]; ++cx) {
                const int cfg = col[size_t(cx) + 1] | col[size_t(cx) + 2] << 1;
                if (cfg == 0 || cfg == 255) continue;
                out.push_back({cx, uint8_t(cfg)});
                nodes += T.count[size_t(cfg)];
                for (int ax = 0; ax < 3; ++ax) quads += (cfg & 1) != (cfg >> (1 << ax) & 1);
            }
        }
        rs[size_t(ny)] = uint32_t(out.size());
        scan.nodes[s] = nodes;
        scan.quads[s] = quads;
    }, 1);
    return scan;
}

SlabStarts slabStarts(const SlabScan& scan) {
    const size_t nz = scan.mixed.size();
    SlabStarts st;
    st.node.assign(nz + 1, 0);
    st.quad.assign(nz + 1, 0);
    st.mixed.assign(nz + 1, 0);
    for (size_t s = 0; s < nz; ++s) {
        st.node[s + 1] = st.node[s] + scan.nodes[s];
        st.quad[s + 1] = st.quad[s] + scan.quads[s];
        st.mixed[s + 1] = st.mixed[s] + scan.mixed[s].size();
    }
    return st;
}

/// Refuses a mask without surface, and nets beyond 32-bit node ids or the memory budget.
void checkNodeCount(const BinaryMask& mask, uint64_t nodeCount) {
    if (nodeCount == 0) {
        throw UserError("the mask has no surface: " +
                        std::string(mask.countInside() ? "" : "no voxel is inside (empty mask); ") +
                        "a mask needs at least one inside voxel");
    }
    if (nodeCount >= (uint64_t(1) << 31)) throw ResourceError("surface net: more than 2^31 nodes");
    checkMemoryBudget(double(nodeCount) * (24 + 12 + 1 + 4 * kMaxLinks + 8 + 6 * 48), "the surface net (" +
                                                                                         std::to_string(nodeCount) + " nodes)");
}

/// Pass 2, per slab: the flat mixed-cube index, node ids in lattice order, the nodes at
/// their cube centres (one per sheet of the cube). Frees the scan's cube lists.
MixedIndex placeNodes(const BinaryMask& mask, SlabScan& scan, const SlabStarts& st, SurfaceNet& net, bool threaded) {
    const ComponentTable& T = components();
    const int ny = mask.dims[1] + 1, nz = mask.dims[2] + 1;
    const uint64_t nodeCount = st.node.back();
    const size_t M = st.mixed.back();
    MixedIndex mi;
    mi.T = &T;
    mi.ny = size_t(ny);
    mi.cx.resize(M);
    mi.cfg.resize(M);
    mi.node.resize(M);
    mi.rowStart.resize(size_t(nz) * size_t(ny) + 1);
    mi.rowStart.back() = uint32_t(M);
    net.nodes.resize(nodeCount);
    net.cube.resize(nodeCount);
    net.parity.resize(nodeCount);
    std::vector<uint64_t> slabAmbiguous(size_t(nz), 0);
    forRange(size_t(nz), threaded, [&](size_t s) {
        const int cz = int(s) - 1;
        const auto& mixed = scan.mixed[s];
        const auto& rs = scan.rowStart[s];
        const size_t m0 = st.mixed[s];
        for (int cy = -1; cy < mask.dims[1]; ++cy) mi.rowStart[s * size_t(ny) + size_t(cy + 1)] = uint32_t(m0 + rs[size_t(cy + 1)]);
        uint64_t id = st.node[s];
        for (int cy = -1; cy < mask.dims[1]; ++cy)
            for (uint32_t t = rs[size_t(cy + 1)]; t < rs[size_t(cy + 2)]; ++t) {
                const int cx = mixed[t].cx, cfg = mixed[t].cfg;
                mi.cx[m0 + t] = cx;
                mi.cfg[m0 + t] = uint8_t(cfg);
                mi.node[m0 + t] = uint32_t(id);
                const int k = T.count[size_t(cfg)];
                if (k > 1) ++slabAmbiguous[s];
                for (int c = 0; c < k; ++c, ++id) {
                    net.nodes[id] = mask.position(cx + 0.5, cy + 0.5, cz + 0.5);
                    net.cube[id] = {cx, cy, cz};
                    net.parity[id] = uint8_t((cx + cy + cz) & 1);
                }
            }
        std::vector<MixedCube>().swap(scan.mixed[s]);
    }, 1);
    net.ambiguousCubes = std::accumulate(slabAmbiguous.begin(), slabAmbiguous.end(), uint64_t(0));
    return mi;
}

/// Pass 3, per slab: one quad per mixed voxel edge, found at the cube whose corner 0 is the
/// edge's lower end, written straight into place (counts from pass 1).
void buildQuads(const MixedIndex& mi, const SlabStarts& st, SurfaceNet& net, bool threaded) {
    const size_t nz = st.quad.size() - 1;
    net.quads.resize(st.quad.back());
    forRange(nz, threaded, [&](size_t s) {
        const int cz = int(s) - 1;
        size_t qi = st.quad[s];
        for (size_t m = st.mixed[s]; m < st.mixed[s + 1]; ++m) {
            const int cfg = mi.cfg[m];
            const std::array<int, 3> u{mi.cx[m], net.cube[mi.node[m]][1], cz};
            for (int a = 0; a < 3; ++a) {
                const bool lowIn = cfg & 1, highIn = cfg >> (1 << a) & 1;
                if (lowIn == highIn) continue;
                std::array<int, 3> v = u;
                if (!lowIn) v[size_t(a)] += 1;
                const int b = (a + 1) % 3, c = (a + 2) % 3;
                std::array<std::array<int, 3>, 4> cubes{u, u, u, u};
                // counter-clockwise around +e_a (e_a x e_b = e_c), seen from the outside voxel
                cubes[1][size_t(b)] -= 1;
                cubes[2][size_t(b)] -= 1;
                cubes[2][size_t(c)] -= 1;
                cubes[3][size_t(c)] -= 1;
                if (!lowIn) std::swap(cubes[1], cubes[3]);
                SurfaceNet::Quad& q = net.quads[qi++];
                for (int n = 0; n < 4; ++n) q.nodes[size_t(n)] = mi.nodeOf(cubes[size_t(n)], v);
                q.voxel = v;
                q.dir = uint8_t(2 * a + (lowIn ? 1 : 0)); // towards the outside voxel
            }
        }
    }, 1);
}

/// The links of node n (see buildLinks), copied to out unless it is null; returns their count.
int nodeLinks(const SurfaceNet& net, const MixedIndex& mi, size_t n, uint32_t* out) {
    const ComponentTable& T = *mi.T;
    const std::array<int, 3>& C = net.cube[n];
    const size_t m = mi.find(C);
    const int cfg = mi.cfg[m], K = int(n - mi.node[m]);
    int cnt = 0;
    uint32_t tmp[24];
    auto add = [&](uint32_t to) {
        for (int t = 0; t < cnt; ++t)
            if (tmp[t] == to) return;
        tmp[cnt++] = to;
    };
    for (int a = 0; a < 3; ++a) {
        const int b = (a + 1) % 3, c = (a + 2) % 3;
        for (int e = 0; e < 4; ++e) {
            const int ob = e & 1, oc = (e >> 1) & 1;
            const int p = (ob << b) | (oc << c);
            const int q = p | (1 << a);
            const int ip = (cfg >> p) & 1, iq = (cfg >> q) & 1;
            if (ip == iq) continue;
            const int inCorner = ip ? p : q;
            if (T.comp[size_t(cfg)][size_t(inCorner)] != K) continue;
            const std::array<int, 3> v{C[0] + (inCorner & 1), C[1] + ((inCorner >> 1) & 1), C[2] + ((inCorner >> 2) & 1)};
            std::array<int, 3> c1 = C;
            c1[size_t(b)] += ob ? 1 : -1;
            add(mi.nodeOf(c1, v));
            std::array<int, 3> c2 = C;
            c2[size_t(c)] += oc ? 1 : -1;
            add(mi.nodeOf(c2, v));
        }
    }
    if (cnt > kMaxLinks) throw std::logic_error("surface net: more than 12 links at a node");
    if (out) std::copy(tmp, tmp + cnt, out);
    return cnt;
}

/// Pass 4, per node (count, then fill): the links are the quad sides, i.e. for every mixed
/// edge of the node's cube whose inside voxel is in the node's sheet, the nodes holding that
/// voxel in the two cubes across the faces that contain the edge.
void buildLinks(const MixedIndex& mi, SurfaceNet& net, bool threaded) {
    const size_t nodeCount = net.nodes.size();
    net.linkStart.assign(nodeCount + 1, 0);
    forRange(nodeCount, threaded, [&](size_t n) { net.linkStart[n + 1] = uint32_t(nodeLinks(net, mi, n, nullptr)); });
    for (size_t n = 0; n < nodeCount; ++n) net.linkStart[n + 1] += net.linkStart[n];
    net.links.resize(net.linkStart.back());
    forRange(nodeCount, threaded, [&](size_t n) { nodeLinks(net, mi, n, net.links.data() + net.linkStart[n]); });
}

} // namespace

SurfaceNet buildSurfaceNet(const BinaryMask& mask, bool threaded) {
    for (int a = 0; a < 3; ++a)
        if (mask.dims[a] < 1) throw UserError("surface net: the mask has an empty dimension");
    if (mask.inside.size() != size_t(mask.dims[0]) * mask.dims[1] * mask.dims[2])
        throw UserError("surface net: mask data size does not match its dimensions");
    // Only the mixed cubes are stored, per cube row and sorted by cx (found by binary
    // search): a dense cube lattice would grow with the volume, not with the surface.
    SlabScan scan = scanMixedCubes(mask, threaded);
    const SlabStarts starts = slabStarts(scan);
    checkNodeCount(mask, starts.node.back());
    SurfaceNet net;
    const MixedIndex mixed = placeNodes(mask, scan, starts, net, threaded);
    buildQuads(mixed, starts, net, threaded);
    buildLinks(mixed, net, threaded);
    return net;
}

void placeNodesAtCrossings(SurfaceNet& net, const BinaryMask& mask, const std::vector<float>& field, float iso,
                           float outside, bool threaded) {
    const ComponentTable& T = components();
    auto value = [&](int i, int j, int k) {
        if (i < 0 || j < 0 || k < 0 || i >= mask.dims[0] || j >= mask.dims[1] || k >= mask.dims[2]) return outside;
        return field[mask.index(i, j, k)];
    };
    // The component of node n is its rank among the nodes of its cube.
    forRange(net.nodes.size(), threaded, [&](size_t n) {
        const auto C = net.cube[n];
        int K = 0;
        for (size_t m = n; m > 0 && net.cube[m - 1] == C; --m) ++K;
        const int cfg = cubeConfig(mask, C);
        Vec3d sum(0.0);
        int cnt = 0;
        // The 12 cube edges (corner pairs differing in one bit, p < q).
        static constexpr int kEdge[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                             {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
        for (const auto& edge : kEdge) {
                const int p = edge[0], q = edge[1];
                const int bp = (cfg >> p) & 1, bq = (cfg >> q) & 1;
                if (bp == bq) continue; // not a mixed edge
                const int insideCorner = bp ? p : q;
                if (int(T.comp[size_t(cfg)][size_t(insideCorner)]) != K) continue;
                const auto op = cornerOffset(p), oq = cornerOffset(q);
                const double fp = value(C[0] + op[0], C[1] + op[1], C[2] + op[2]);
                const double fq = value(C[0] + oq[0], C[1] + oq[1], C[2] + oq[2]);
                double t = fq != fp ? (double(iso) - fp) / (fq - fp) : 0.5;
                t = std::clamp(t, 0.0, 1.0);
                sum += mask.position(C[0] + op[0] + t * (oq[0] - op[0]), C[1] + op[1] + t * (oq[1] - op[1]),
                                     C[2] + op[2] + t * (oq[2] - op[2]));
                ++cnt;
            }
        if (cnt) net.nodes[n] = clampTo(sum / double(cnt), nodeBounds(mask, C));
    });
}

double membraneEnergy(const SurfaceNet& net) {
    std::vector<double> e(net.nodes.size(), 0.0);
    forRange(net.nodes.size(), true, [&](size_t n) {
        double s = 0.0;
        for (uint32_t l = net.linkStart[n]; l < net.linkStart[n + 1]; ++l)
            if (net.links[l] > n) s += (net.nodes[net.links[l]] - net.nodes[n]).lengthSqr();
        e[n] = s;
    });
    return orderedSum(e);
}

namespace {

/// Relative energy change per iteration below which the paper's relaxation has converged.
/// 1e-6: the energy then changes in its sixth digit, node moves are < 1e-3 voxel.
constexpr double kPaperEnergyTolerance = 1e-6;

RelaxResult relaxPaper(SurfaceNet& net, const BinaryMask& mask, int maxIt, bool threaded) {
    RelaxResult r;
    r.energyName = "membrane (sum of squared link lengths)";
    r.energyInitial = r.energyFinal = membraneEnergy(net);
    std::vector<uint32_t> colour[2];
    for (uint32_t n = 0; n < net.nodes.size(); ++n) colour[net.parity[n]].push_back(n);
    double prev = r.energyInitial;
    r.converged = false;
    for (int it = 0; it < maxIt; ++it) {
        // red-black Gauss-Seidel: linked nodes have opposite parity, so each half-step
        // reads only the other colour (deterministic in parallel).
        for (int c = 0; c < 2; ++c) {
            const auto& ids = colour[c];
            forRange(ids.size(), threaded, [&](size_t t) {
                const uint32_t n = ids[t];
                const uint32_t b = net.linkStart[n], e = net.linkStart[n + 1];
                if (b == e) return;
                Vec3d m(0.0);
                for (uint32_t l = b; l < e; ++l) m += net.nodes[net.links[l]];
                net.nodes[n] = clampTo(m / double(e - b), nodeBounds(mask, net.cube[n]));
            });
        }
        const double E = membraneEnergy(net);
        r.energies.push_back(E);
        r.iterations = it + 1;
        r.energyFinal = E;
        if (prev - E <= kPaperEnergyTolerance * prev) {
            r.converged = true;
            break;
        }
        prev = E;
    }
    if (maxIt == 0) r.converged = true;
    return r;
}

/// Step of the curvature-variation update: the bi-Laplacian-like operator's spectrum lies
/// in [0, 4] (the umbrella's in [-2, 0]), so explicit steps are stable below 0.5; near
/// that bound the flow converges fastest, at the same final error.
constexpr double kCesnStep = 0.45;
/// Relative change of the curvature-variation energy per iteration below which cesn has
/// converged: nodes then move by well under 0.01 voxel per iteration.
constexpr double kCesnEnergyTolerance = 1e-2;
/// ... for this many consecutive iterations: on anisotropic lattices the energy pauses
/// after a few iterations before the long inter-slice links relax, and a single calm
/// iteration would stop there.
constexpr int kCesnCalmIterations = 5;
/// Energy (relative to the initial one) below which the net counts as converged even while
/// it still falls by more than 1 % per iteration (a geometric decay towards zero).
constexpr double kCesnEnergyFloor = 1e-6;

/// Nodes per chunk of the deterministic reductions: partial sums over fixed node ranges,
/// added in chunk order, so the totals do not depend on how TBB splits the work.
constexpr size_t kReduceChunk = 2048;

/// Runs f(begin, end, chunk) over fixed chunks of [0, n) and returns the chunk count.
template <typename F>
size_t forChunks(size_t n, bool threaded, F&& f) {
    const size_t chunks = (n + kReduceChunk - 1) / kReduceChunk;
    forRange(chunks, threaded, [&](size_t c) { f(c * kReduceChunk, std::min(n, (c + 1) * kReduceChunk), c); }, 1);
    return chunks;
}

/// 1 / n for the link counts a node can have (0 unused).
constexpr std::array<double, kMaxLinks + 1> kInverse = {0.0,       1.0,       1.0 / 2,  1.0 / 3,  1.0 / 4,
                                                         1.0 / 5,   1.0 / 6,   1.0 / 7,  1.0 / 8,  1.0 / 9,
                                                         1.0 / 10,  1.0 / 11,  1.0 / 12};

inline Vec3d clampBox(const Vec3d& p, const Vec3d& lo, const Vec3d& hi) {
    return Vec3d(std::clamp(p[0], lo[0], hi[0]), std::clamp(p[1], lo[1], hi[1]), std::clamp(p[2], lo[2], hi[2]));
}

/// Each node's quads as (next, opposite, previous) seen from the node, in quad order:
/// node n's are ring[start[n] .. start[n + 1]).
struct QuadRing {
    std::vector<uint32_t> start;
    std::vector<std::array<uint32_t, 3>> ring;
};

QuadRing quadRing(const SurfaceNet& net) {
    const size_t N = net.nodes.size();
    QuadRing q;
    std::vector<uint32_t>& qStart = q.start;
    qStart.assign(N + 1, 0);
    for (const auto& quad : net.quads)
        for (uint32_t v : quad.nodes) ++qStart[v + 1];
    for (size_t n = 0; n < N; ++n) qStart[n + 1] += qStart[n];
    q.ring.resize(net.quads.size() * 4);
    std::vector<uint32_t> fill(qStart.begin(), qStart.end() - 1);
    for (const auto& quad : net.quads)
        for (int k = 0; k < 4; ++k)
            q.ring[fill[quad.nodes[size_t(k)]]++] = {quad.nodes[size_t((k + 1) & 3)], quad.nodes[size_t((k + 2) & 3)],
                                                     quad.nodes[size_t((k + 3) & 3)]};
    return q;
}

/// The connected components of the net along its links: group of every node, numbered
/// in the order of their first node.
struct NetComponents {
    std::vector<int32_t> nodeGroup;
    size_t count = 0;
};

NetComponents netComponents(const SurfaceNet& net) {
    const size_t N = net.nodes.size();
    std::vector<uint32_t> parent(N);
    std::iota(parent.begin(), parent.end(), 0u);
    auto find = [&](uint32_t x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
    };
    for (uint32_t n = 0; n < N; ++n)
        for (uint32_t l = net.linkStart[n]; l < net.linkStart[n + 1]; ++l) {
            const uint32_t a = find(n), b = find(net.links[l]);
            if (a != b) parent[std::max(a, b)] = std::min(a, b);
        }
    NetComponents c;
    c.nodeGroup.resize(N);
    std::vector<int32_t> rootGroup(N, -1);
    for (uint32_t n = 0; n < N; ++n) {
        const uint32_t root = find(n);
        if (rootGroup[root] < 0) rootGroup[root] = int32_t(c.count++);
        c.nodeGroup[n] = rootGroup[root];
    }
    return c;
}

/// Volume each component keeps: the one it encloses with its nodes at the cube centres,
/// exactly voxel count x voxel volume (a cavity counts negative), relative to ref.
std::vector<double> targetVolumes(const SurfaceNet& net, const BinaryMask& mask, const Vec3d& ref,
                                  const NetComponents& comp) {
    std::vector<double> target(comp.count, 0.0);
    std::vector<Vec3d> centre(net.nodes.size());
    for (size_t n = 0; n < net.nodes.size(); ++n) {
        const auto& cb = net.cube[n];
        centre[n] = mask.position(cb[0] + 0.5, cb[1] + 0.5, cb[2] + 0.5) - ref;
    }
    for (const auto& q : net.quads) {
        const Vec3d &a = centre[q.nodes[0]], &b = centre[q.nodes[1]], &c = centre[q.nodes[2]], &d = centre[q.nodes[3]];
        target[size_t(comp.nodeGroup[q.nodes[0]])] += (a + b + c + d).dot((c - a).cross(d - b)) / 24.0;
    }
    return target;
}

/// cesn's flow: every iteration is two parallel passes over the nodes (A: surface
/// quantities and volume; B: curvature variation and the next positions) and reductions
/// in fixed chunks. Positions are relative to `ref` (the volume is homogeneous in them),
/// arrays are per quantity (SoA).
///
/// Quad volume. A quad (a, b, c, d) with S = a + b + c + d and vector area N = (c - a) x (d - b)
/// (twice its projected area, the same for every rotation of the quad) bounds, with the
/// origin, the volume S.N / 24: the mean of its two triangulations, exact for planar quads.
/// Its gradient at a is (N + S x (d - b)) / 24 = (b x d + c x (d - b)) / 12, with b the next
/// and d the previous vertex,
/// and since the total volume V is a homogeneous cubic of the positions, V = sum_i x_i . grad_i / 3
/// (Euler), so volume, gradient and normal (sum of N) all come from one pass over each
/// node's quads.
class CesnFlow {
public:
    CesnFlow(const SurfaceNet& net, const BinaryMask& mask, bool threaded)
        : net(net), threaded(threaded), N(net.nodes.size()), rings(quadRing(net)), comp(netComponents(net)),
          G(comp.count), ref(mask.position(0.5 * mask.dims[0], 0.5 * mask.dims[1], 0.5 * mask.dims[2])), x(N),
          xNext(N), lo(N), hi(N), normal(N), grad(N), H(N), vol(N), gg(N),
          chunks((N + kReduceChunk - 1) / kReduceChunk), partV(chunks), partG(chunks), partE(chunks), delta(G) {
        forRange(N, threaded, [&](size_t n) {
            const Bounds b = nodeBounds(mask, net.cube[n]);
            lo[n] = b.lo - ref;
            hi[n] = b.hi - ref;
            x[n] = net.nodes[n] - ref;
        });
        target = targetVolumes(net, mask, ref, comp);
    }

    /// Pass A, one sweep over each node's quads and links at the current positions: the
    /// normal (sum of the quads' vector areas), H_i (the normal part of the umbrella
    /// Laplacian, h^2 times the mean curvature), the volume gradient and the node's share of
    /// the volume; then the components' volume factors.
    void surfacePass() {
        static_assert(sizeof(Vec3d) == 3 * sizeof(double), "Vec3d is three packed doubles");
        const std::vector<uint32_t>& qStart = rings.start;
        const std::vector<std::array<uint32_t, 3>>& ring = rings.ring;
        const double* X = &x[0][0];
        forChunks(N, threaded, [&](size_t b, size_t e, size_t c) {
            double sv = 0.0, sg = 0.0;
            for (size_t i = b; i < e; ++i) {
                const Vec3d a = x[i];
                // sum over the quads (a, B, C, D): N = (C - a) x (D - B) = C x (D - B) - a x (D - B),
                // grad = (N + S x (D - B)) / 24 = (B x D + C x (D - B)) / 12
                // (scalar code on plain doubles: gcc vectorises the Vec3d form through the
                // stack, with a store-forwarding stall)
                double u0 = 0, u1 = 0, u2 = 0; // sum of D - B
                double c0 = 0, c1 = 0, c2 = 0; // sum of C x (D - B)
                double b0 = 0, b1 = 0, b2 = 0; // sum of B x D
                for (uint32_t t = qStart[i]; t < qStart[i + 1]; ++t) {
                    const auto& rq = ring[t];
                    const double* B = X + 3 * size_t(rq[0]);
                    const double* C = X + 3 * size_t(rq[1]);
                    const double* D = X + 3 * size_t(rq[2]);
                    const double e0 = D[0] - B[0], e1 = D[1] - B[1], e2 = D[2] - B[2];
                    u0 += e0;
                    u1 += e1;
                    u2 += e2;
                    c0 += C[1] * e2 - C[2] * e1;
                    c1 += C[2] * e0 - C[0] * e2;
                    c2 += C[0] * e1 - C[1] * e0;
                    b0 += B[1] * D[2] - B[2] * D[1];
                    b1 += B[2] * D[0] - B[0] * D[2];
                    b2 += B[0] * D[1] - B[1] * D[0];
                }
                const Vec3d sDB(u0, u1, u2), sCDB(c0, c1, c2), sBD(b0, b1, b2);
                const Vec3d s = sCDB - a.cross(sDB);
                // products by reciprocals, not divisions: this pass is the hot loop
                Vec3d g = (sBD + sCDB) * (1.0 / 12.0);
                grad[i] = g;
                vol[i] = a.dot(g) * (1.0 / 3.0);
                gg[i] = g.lengthSqr();
                sv += vol[i];
                sg += gg[i];
                const double len2 = s.lengthSqr();
                const Vec3d nrm = len2 > 0 ? s * (1.0 / std::sqrt(len2)) : Vec3d(0.0);
                normal[i] = nrm;
                const uint32_t lb = net.linkStart[i], le = net.linkStart[i + 1];
                Vec3d m(0.0);
                for (uint32_t l = lb; l < le; ++l) m += x[net.links[l]];
                H[i] = le > lb ? (m * kInverse[le - lb] - a).dot(nrm) : 0.0;
            }
            partV[c] = sv;
            partG[c] = sg;
        });
        volumeFactors();
    }

    /// Pass B: the curvature variation dH_i = mean_j H_j - H_i and its energy (returned); the
    /// next positions (into xNext, used only if the iteration goes on) take the flow step
    /// -step dH_i n_i and the volume correction delta grad V of the current positions together.
    double variationPass() {
        forChunks(N, threaded, [&](size_t b, size_t e, size_t c) {
            double se = 0.0;
            for (size_t i = b; i < e; ++i) {
                const uint32_t lb = net.linkStart[i], le = net.linkStart[i + 1];
                Vec3d blo, bhi;
                bounds(i, blo, bhi);
                if (lb == le) {
                    xNext[i] = x[i];
                    continue;
                }
                double m = 0;
                for (uint32_t l = lb; l < le; ++l) m += H[net.links[l]];
                const double d = m * kInverse[le - lb] - H[i];
                se += d * d;
                xNext[i] = clampBox(x[i] + delta[size_t(comp.nodeGroup[i])] * grad[i] - kCesnStep * d * normal[i], blo, bhi);
            }
            partE[c] = se;
        });
        double E = 0.0;
        for (size_t c = 0; c < chunks; ++c) E += partE[c];
        return E;
    }

    /// Moves on to the positions variationPass computed.
    void advance() { x.swap(xNext); }

    /// The volume correction of the current positions alone (after surfacePass), so every
    /// component ends at its target volume.
    void correctVolume() {
        forRange(N, threaded, [&](size_t i) {
            Vec3d blo, bhi;
            bounds(i, blo, bhi);
            x[i] = clampBox(x[i] + delta[size_t(comp.nodeGroup[i])] * grad[i], blo, bhi);
        });
    }

    /// Writes the positions back into the net (world units again).
    void store(SurfaceNet& out) const {
        forRange(N, threaded, [&](size_t n) { out.nodes[n] = x[n] + ref; });
    }

private:
    void bounds(size_t i, Vec3d& blo, Vec3d& bhi) const {
        blo = lo[i];
        bhi = hi[i];
    }
    // Volume deficit of every component from the per-node shares -> Newton factors delta.
    void volumeFactors() {
        if (G == 1) {
            double V = 0.0, GG = 0.0;
            for (size_t c = 0; c < chunks; ++c) {
                V += partV[c];
                GG += partG[c];
            }
            delta[0] = GG > 0 ? (target[0] - V) / GG : 0.0;
        } else {
            std::vector<double> V(G, 0.0), GG(G, 0.0);
            for (size_t i = 0; i < N; ++i) {
                V[size_t(comp.nodeGroup[i])] += vol[i];
                GG[size_t(comp.nodeGroup[i])] += gg[i];
            }
            for (size_t g = 0; g < G; ++g) delta[g] = GG[g] > 0 ? (target[g] - V[g]) / GG[g] : 0.0;
        }
    }

    const SurfaceNet& net;
    const bool threaded;
    const size_t N;
    const QuadRing rings;
    const NetComponents comp;
    const size_t G;
    const Vec3d ref;
    std::vector<Vec3d> x, xNext, lo, hi, normal, grad;
    std::vector<double> H, vol, gg;
    const size_t chunks;
    std::vector<double> partV, partG, partE, delta, target;
};

RelaxResult relaxCesn(SurfaceNet& net, const BinaryMask& mask, int maxIt, bool threaded) {
    RelaxResult r;
    r.energyName = "curvature variation (sum over nodes of squared umbrella-Laplacian change of H)";
    // Volume constraint: each connected component of the net keeps the volume it encloses
    // with its nodes at the cube centres, the unbiased estimate a binary mask gives.
    CesnFlow flow(net, mask, threaded);
    flow.surfacePass();
    r.energyInitial = r.energyFinal = flow.variationPass();
    double prev = r.energyInitial;
    r.converged = false;
    int calm = 0;
    for (int it = 0; it < maxIt; ++it) {
        flow.advance();
        flow.surfacePass();
        const double E = flow.variationPass();
        r.energies.push_back(E);
        r.iterations = it + 1;
        r.energyFinal = E;
        calm = std::abs(prev - E) <= kCesnEnergyTolerance * prev ? calm + 1 : 0;
        if (calm >= kCesnCalmIterations || E <= kCesnEnergyFloor * r.energyInitial) {
            r.converged = true;
            break;
        }
        prev = E;
    }
    if (maxIt == 0) r.converged = true;
    // The loop ends on positions whose volume correction is still pending (it rides with the
    // next flow step): apply it alone, so every component ends at its target volume.
    flow.surfacePass();
    flow.correctVolume();
    flow.store(net);
    return r;
}

} // namespace

RelaxResult relaxNet(SurfaceNet& net, const BinaryMask& mask, const RelaxOptions& o) {
    switch (o.method) {
    case NetMethod::Paper:
        return relaxPaper(net, mask, o.maxIterations < 0 ? kPaperMaxIterations : o.maxIterations, o.threaded);
    case NetMethod::Cesn:
        return relaxCesn(net, mask, o.maxIterations < 0 ? kCesnMaxIterations : o.maxIterations, o.threaded);
    default: {
        RelaxResult r;
        r.energyName = "membrane (sum of squared link lengths)";
        r.energyInitial = r.energyFinal = membraneEnergy(net);
        return r;
    }
    }
}

TriangleMesh triangulateNet(const SurfaceNet& net, const BinaryMask& mask, NetMeshStats* stats) {
    TriangleMesh mesh;
    mesh.points.assign(net.nodes.begin(), net.nodes.end());
    mesh.triangles.reserve(net.quads.size() * 2);
    const CubeIndex ci(mask);
    std::unordered_map<uint64_t, uint32_t> arcs;
    NetMeshStats st;
    std::vector<uint32_t> poly;
    for (const SurfaceNet::Quad& q : net.quads) {
        const std::array<int, 3>& v = q.voxel;
        poly.clear();
        bool anyArc = false;
        for (int s = 0; s < 4; ++s) {
            const uint32_t n0 = q.nodes[size_t(s)], n1 = q.nodes[size_t((s + 1) % 4)];
            poly.push_back(n0);
            const auto& C0 = net.cube[n0];
            const auto& C1 = net.cube[n1];
            int t = 0;
            while (C0[size_t(t)] == C1[size_t(t)]) ++t; // the axis across the shared face
            const int plane = std::max(C0[size_t(t)], C1[size_t(t)]);
            const int x = (t + 1) % 3, y = (t + 2) % 3;
            auto in = [&](int dx, int dy) {
                std::array<int, 3> p{};
                p[size_t(t)] = plane;
                p[size_t(x)] = C0[size_t(x)] + dx;
                p[size_t(y)] = C0[size_t(y)] + dy;
                return mask.at(p[0], p[1], p[2]) != 0;
            };
            const bool a00 = in(0, 0), a11 = in(1, 1), a01 = in(0, 1), a10 = in(1, 0);
            if (!(a00 == a11 && a01 == a10 && a00 != a01)) continue;
            // Checkerboard face: one vertex on the face for the sheet around corner v.
            anyArc = true;
            const std::array<int, 3> lowCube = C0[size_t(t)] < C1[size_t(t)] ? C0 : C1;
            const int cx = v[size_t(x)] - C0[size_t(x)], cy = v[size_t(y)] - C0[size_t(y)];
            const uint64_t key = uint64_t(ci(lowCube)) << 5 | uint64_t(t) << 2 | uint64_t(cx | cy << 1);
            auto it = arcs.find(key);
            if (it == arcs.end()) {
                Vec3d mid = 0.5 * (net.nodes[n0] + net.nodes[n1]);
                // index coordinates of the vertex: on the face plane, in the quarter next to v
                double idx[3];
                for (int a = 0; a < 3; ++a) idx[a] = mid[a] / mask.spacing[a] - mask.offset[size_t(a)];
                idx[t] = plane;
                for (int a : {x, y}) {
                    const double lo = v[size_t(a)] == C0[size_t(a)] ? v[size_t(a)] + kCubeMargin : v[size_t(a)] - 0.5 + kCubeMargin;
                    const double hi = v[size_t(a)] == C0[size_t(a)] ? v[size_t(a)] + 0.5 - kCubeMargin : v[size_t(a)] - kCubeMargin;
                    idx[a] = std::clamp(idx[a], lo, hi);
                }
                it = arcs.emplace(key, uint32_t(mesh.points.size())).first;
                mesh.points.push_back(mask.position(idx[0], idx[1], idx[2]));
                ++st.arcVertices;
            }
            poly.push_back(it->second);
        }
        if (!anyArc) {
            const auto& P = mesh.points;
            const uint32_t a = q.nodes[0], b = q.nodes[1], c = q.nodes[2], d = q.nodes[3];
            if ((P[a] - P[c]).lengthSqr() <= (P[b] - P[d]).lengthSqr()) {
                mesh.triangles.emplace_back(a, b, c);
                mesh.triangles.emplace_back(a, c, d);
            } else {
                mesh.triangles.emplace_back(a, b, d);
                mesh.triangles.emplace_back(b, c, d);
            }
            continue;
        }
        Vec3d centre(0.0);
        for (uint32_t p : poly) centre += mesh.points[p];
        const uint32_t cid = uint32_t(mesh.points.size());
        mesh.points.push_back(centre / double(poly.size()));
        ++st.centroidVertices;
        for (size_t k = 0; k < poly.size(); ++k)
            mesh.triangles.emplace_back(cid, poly[k], poly[(k + 1) % poly.size()]);
    }
    if (stats) *stats = st;
    return mesh;
}

} // namespace dmap
