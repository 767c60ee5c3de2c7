// render/march/fetch.h: how the marcher reads one grid: leaves made ready (lazily
// decoded ones decoded first), a cell's 8 corners, blocks of lattice values, and
// the 7-sample Equation 1 stencil of the normals.
#pragma once

#include "render/march/accel.h"
#include "render/march/cell_solve.h"

#include <emmintrin.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace dmap::detail {

/// One grid's values as the marcher reads them; one per thread (it holds an accessor).
template <typename BuildT>
class CellFetcher {
public:
    using GridT = nanovdb::NanoGrid<BuildT>;
    using AccT = nanovdb::DefaultReadAccessor<BuildT>;
    using LeafT = typename GridT::TreeType::LeafNodeType;

    /// Lazily decoded leaves: those of accel.lazy.
    CellFetcher(const GridT& grid, const MarchAccel<BuildT>& accel)
        : mGrid(grid), mAccel(accel), mAcc(grid.getAccessor()), mLazy(accel.lazy), mInvVs(1.0 / grid.voxelSize()[0]) {}

    const GridT& grid() const { return mGrid; }

    /// The 8 cell corners from c to c + (1,1,1), in voxels.
    void fetchCell(const nanovdb::Coord& c, double v[8]) const { fetchCell(c, probe(c), v); }

    /// Trilinearly interpolated distance (voxels) at an index-space point.
    double sample(const Vec3d& p) const {
        const nanovdb::Coord c(ifloor(p[0]), ifloor(p[1]), ifloor(p[2]));
        return sample(p, c, probe(c));
    }
    /// The same with p's cell c and its leaf (or null) already known.
    double sample(const Vec3d& p, const nanovdb::Coord& c, const LeafT* leaf) const {
        double v[8];
        fetchCell(c, leaf, v);
        return trilinear(v, p[0] - c[0], p[1] - c[1], p[2] - c[2]);
    }

    /// Sign of the trilinear field at p in cell c (leaf: its leaf, or null): in a
    /// leaf cell whose corners share one sign (its bit clear in that sign's cell
    /// mask) the lower corner's sign, without the 8-corner sample.
    int signAt(const Vec3d& p, const nanovdb::Coord& c, const LeafT* leaf) const {
        if (leaf) {
            const uint32_t n = LeafT::CoordToOffset(c);
            const int s = signOf(double(nodeOf(leaf)->getValue(n)));
            if (!((mAccel.cells(leaf, s)[n >> 6] >> (n & 63)) & 1)) return s;
        }
        return signOf(sample(p, c, leaf));
    }

    /// The N^3 lattice values from base to base + (N-1) times scale (mInvVs: voxels),
    /// out[(x * N + y) * N + z]: one tree lookup per leaf the block touches (at most
    /// 8), then direct reads.
    template <int N>
    void gather(const nanovdb::Coord& base, double* out, double scale) const {
        static_assert(N >= 1 && N <= 8, "a block spans at most 2 leaves per axis");
        const LeafT* leaves[2][2][2];
        double tiles[2][2][2];
        const nanovdb::Coord lo = base & ~int(LeafT::MASK);
        const nanovdb::Coord last = base.offsetBy(N - 1, N - 1, N - 1);
        const int nx = (last[0] & ~int(LeafT::MASK)) != lo[0], ny = (last[1] & ~int(LeafT::MASK)) != lo[1],
                  nz = (last[2] & ~int(LeafT::MASK)) != lo[2];
        for (int i = 0; i <= nx; ++i)
            for (int j = 0; j <= ny; ++j)
                for (int k = 0; k <= nz; ++k) {
                    const nanovdb::Coord q = lo.offsetBy(8 * i, 8 * j, 8 * k);
                    const LeafT* leaf = probe(q);
                    leaves[i][j][k] = leaf ? nodeOf(leaf) : nullptr;
                    tiles[i][j][k] = leaf ? 0.0 : double(mAcc.getValue(q)) * scale;
                }
        for (int x = 0; x < N; ++x) {
            const int gx = base[0] + x, i = (gx & ~int(LeafT::MASK)) != lo[0];
            for (int y = 0; y < N; ++y) {
                const int gy = base[1] + y, j = (gy & ~int(LeafT::MASK)) != lo[1];
                for (int z = 0; z < N; ++z) {
                    const int gz = base[2] + z, k = (gz & ~int(LeafT::MASK)) != lo[2];
                    const LeafT* l = leaves[i][j][k];
                    out[(x * N + y) * N + z] =
                        l ? double(l->getValue(uint32_t(((gx & 7) << 6) | ((gy & 7) << 3) | (gz & 7)))) * scale : tiles[i][j][k];
                }
            }
        }
    }

    /// The 12 rows along z of the 4x4x4 lattice block from c - 1 that the 7-sample
    /// stencil at cell c reads, in stored units (not voxels): row r holds the values
    /// at (x, y) = kStencilRows[r] relative to c - 1, z = 0..3. The block lies in the
    /// leaf holding c - 1 and that leaf's + side neighbours (MarchAccel::neighbours):
    /// one tree lookup at most; float rows inside one leaf are one 4-float load.
    static constexpr int kStencilRows[12][2] = {{1, 1}, {1, 2}, {2, 1}, {2, 2}, {0, 1}, {0, 2},
                                                {3, 1}, {3, 2}, {1, 0}, {2, 0}, {1, 3}, {2, 3}};
    void gatherStencil(const nanovdb::Coord& c, float rows[12][4]) const {
        const nanovdb::Coord base = c.offsetBy(-1, -1, -1);
        const LeafT* leaf = probe(base);
        if (!leaf) { // c - 1 in a tile: a lookup per leaf the block touches
            double out[64];
            gather<4>(base, out, 1.0);
            for (int r = 0; r < 12; ++r)
                for (int z = 0; z < 4; ++z) rows[r][z] = float(out[16 * kStencilRows[r][0] + 4 * kStencilRows[r][1] + z]);
            return;
        }
        const uint32_t bx = uint32_t(base[0] & 7), by = uint32_t(base[1] & 7), bz = uint32_t(base[2] & 7);
        // Leaf b = 4 * (x crosses) + 2 * (y crosses) + (z crosses).
        const LeafT* leaves[8] = {nodeOf(leaf)}; // where their values are
        float tiles[8][8]; // a tile neighbour's value, as a row any z offset can read
        { // all 7 (those the block does not reach are not read): no unpredictable branch
            std::fill(tiles[0], tiles[0] + 8, 0.0f); // block 0 is the leaf itself: never a tile
            const auto* nb = mAccel.neighbours(leaf);
            for (uint32_t b = 1; b < 8; ++b) {
                leaves[b] = nb[b].leaf >= 0 ? nodeAt(nb[b].leaf) : nullptr;
                std::fill(tiles[b], tiles[b] + 8, nb[b].tile); // (read only for a tile; filled always: no branch)
            }
        }
        // Per axis offset e = 0..3 of the block: the leaf bit and the offset in the leaf.
        uint32_t sx[4], sy[4], ox[4], oy[4];
        for (uint32_t e = 0; e < 4; ++e) {
            sx[e] = ((bx + e) >> 3) << 2;
            sy[e] = ((by + e) >> 3) << 1;
            ox[e] = ((bx + e) & 7) << 6;
            oy[e] = ((by + e) & 7) << 3;
        }
        if constexpr (std::is_same_v<BuildT, float>) {
            // Per block: where its rows start (a tile: its 8-value row, any row offset masked off).
            const float* start[8];
            uint32_t rowMask[8];
            for (uint32_t b = 0; b < 8; ++b) {
                start[b] = leaves[b] ? leaves[b]->data()->mValues : tiles[b];
                rowMask[b] = leaves[b] ? ~0u : 0u;
            }
#pragma GCC unroll 12
            for (int r = 0; r < 12; ++r) {
                const int x = kStencilRows[r][0], y = kStencilRows[r][1];
                const uint32_t bxy = sx[x] | sy[y], oxy = ox[x] + oy[y];
                const float* q0 = start[bxy] + (oxy & rowMask[bxy]);
                __m128 v;
                if (bz <= 4u) {
                    v = _mm_loadu_ps(q0 + bz);
                } else { // the row crosses into the +z neighbour: z 4..7 here, then 0..3 there
                    const uint32_t b1 = bxy | 1;
                    const __m128 a = _mm_loadu_ps(q0 + 4), c = _mm_loadu_ps(start[b1] + (oxy & rowMask[b1]));
                    const __m128 t = _mm_shuffle_ps(a, c, _MM_SHUFFLE(0, 0, 3, 3)); // a3 a3 c0 c0
                    if (bz == 5) v = _mm_shuffle_ps(a, t, _MM_SHUFFLE(2, 0, 2, 1));      // a1 a2 a3 c0
                    else if (bz == 6) v = _mm_shuffle_ps(a, c, _MM_SHUFFLE(1, 0, 3, 2)); // a2 a3 c0 c1
                    else v = _mm_shuffle_ps(t, c, _MM_SHUFFLE(2, 1, 2, 0));              // a3 c0 c1 c2
                }
                _mm_storeu_ps(rows[r], v);
            }
        } else if constexpr (std::is_same_v<BuildT, nanovdb::Fp8>) {
            // As the float rows, decoding code * quantum + minimum (LeafData<Fp8>::getValue,
            // the same float operations) four lanes at a time; a tile is a row of zero
            // codes with quantum 0 and its value as minimum. A row's 4 codes are the
            // 8 + 8 codes of its two z blocks shifted by bz; lanes past z = 7 take the
            // +z block's quantum and minimum.
            static const uint8_t kZeroCodes[8] = {};
            const uint8_t* start[8];
            uint32_t rowMask[8];
            float qn[8], mn[8];
            for (uint32_t b = 0; b < 8; ++b) {
                const auto* d = leaves[b] ? leaves[b]->data() : nullptr;
                start[b] = d ? d->mCode : kZeroCodes;
                rowMask[b] = d ? ~0u : 0u;
                qn[b] = d ? d->mQuantum : 0.0f;
                mn[b] = d ? d->mMinimum : tiles[b][0];
            }
            const __m128 fromNext = _mm_castsi128_ps(_mm_cmpgt_epi32(_mm_set_epi32(3, 2, 1, 0), _mm_set1_epi32(int(7 - bz))));
            const __m128i zero = _mm_setzero_si128();
#pragma GCC unroll 12
            for (int r = 0; r < 12; ++r) {
                const int x = kStencilRows[r][0], y = kStencilRows[r][1];
                const uint32_t bxy = sx[x] | sy[y], oxy = ox[x] + oy[y], b1 = bxy | 1;
                uint64_t a, c;
                std::memcpy(&a, start[bxy] + (oxy & rowMask[bxy]), 8);
                std::memcpy(&c, start[b1] + (oxy & rowMask[b1]), 8);
                const uint32_t codes = uint32_t(bz ? (a >> (8 * bz)) | (c << (64 - 8 * bz)) : a);
                const __m128i c8 = _mm_cvtsi32_si128(int(codes));
                const __m128 cf = _mm_cvtepi32_ps(_mm_unpacklo_epi16(_mm_unpacklo_epi8(c8, zero), zero));
                const __m128 q = _mm_or_ps(_mm_and_ps(fromNext, _mm_set1_ps(qn[b1])), _mm_andnot_ps(fromNext, _mm_set1_ps(qn[bxy])));
                const __m128 m = _mm_or_ps(_mm_and_ps(fromNext, _mm_set1_ps(mn[b1])), _mm_andnot_ps(fromNext, _mm_set1_ps(mn[bxy])));
                _mm_storeu_ps(rows[r], _mm_add_ps(_mm_mul_ps(cf, q), m));
            }
        } else {
            for (int r = 0; r < 12; ++r) {
                const int x = kStencilRows[r][0], y = kStencilRows[r][1];
                const uint32_t bxy = sx[x] | sy[y], oxy = ox[x] + oy[y];
                for (uint32_t e = 0; e < 4; ++e) {
                    const uint32_t b = bxy | ((bz + e) >> 3), oz = (bz + e) & 7;
                    rows[r][e] = leaves[b] ? float(leaves[b]->getValue(oxy + oz)) : tiles[b][0];
                }
            }
        }
    }


    /// Field value and the six samples one voxel apart along each axis (voxels):
    /// the paper's Equation 1 stencil. The 7 trilinear samples share the 32 inner
    /// lattice values of a 4x4x4 block, gathered once (gatherStencil), and their
    /// lerps: along z per row (the three z cells of the 2x2 core rows at once), then
    /// y, then x, in float, 4 lanes (z cells -1, 0, +1) at a time. Float keeps the
    /// samples to float rounding of the band's values.
    void stencil(const Vec3d& p, double& f0, double fm[3], double fp[3]) const {
        const double fx = ifloor(p[0]), fy = ifloor(p[1]), fz = ifloor(p[2]);
        const nanovdb::Coord c{int(fx), int(fy), int(fz)};
        alignas(16) float R[12][4]; // kStencilRows order
        gatherStencil(c, R);
        const float ax = float(p[0] - fx), ay = float(p[1] - fy), az = float(p[2] - fz);
        alignas(16) float core[4], rim[4][4];
        const __m128 vx = _mm_set1_ps(ax), vy = _mm_set1_ps(ay), vz = _mm_set1_ps(az);
        auto lerp = [](__m128 a, __m128 b, __m128 t) { return _mm_add_ps(a, _mm_mul_ps(t, _mm_sub_ps(b, a))); };
        __m128 L[12]; // per row: lane k the lerp between z = k and k + 1 (cell z = k - 1 relative to c)
        for (int r = 0; r < 12; ++r) {
            const __m128 v = _mm_load_ps(R[r]);
            L[r] = lerp(v, _mm_shuffle_ps(v, v, _MM_SHUFFLE(3, 3, 2, 1)), vz);
        }
        // Along y: Y(x, j) between rows (x, j) and (x, j + 1).
        const __m128 y11 = lerp(L[0], L[1], vy), y21 = lerp(L[2], L[3], vy), y01 = lerp(L[4], L[5], vy),
                     y31 = lerp(L[6], L[7], vy), y10 = lerp(L[8], L[0], vy), y20 = lerp(L[9], L[2], vy),
                     y12 = lerp(L[1], L[10], vy), y22 = lerp(L[3], L[11], vy);
        // Along x: the core cell's three z cells, and the x and y shifted cells (lane 1).
        _mm_store_ps(core, lerp(y11, y21, vx));
        _mm_store_ps(rim[0], lerp(y01, y11, vx));
        _mm_store_ps(rim[1], lerp(y21, y31, vx));
        _mm_store_ps(rim[2], lerp(y10, y20, vx));
        _mm_store_ps(rim[3], lerp(y12, y22, vx));
        f0 = double(core[1]) * mInvVs;
        fm[2] = double(core[0]) * mInvVs; fp[2] = double(core[2]) * mInvVs;
        fm[0] = double(rim[0][1]) * mInvVs; fp[0] = double(rim[1][1]) * mInvVs;
        fm[1] = double(rim[2][1]) * mInvVs; fp[1] = double(rim[3][1]) * mInvVs;
    }
    /// Every leaf the marcher reads comes through here (or probe()): with lazily
    /// decoded leaves it is made ready first, i.e. it and the + side neighbours
    /// its cells and stencils read are decoded. One flag test once ready.
    const LeafT* ready(const LeafT* leaf) const {
        if (mLazy && leaf) {
            const size_t i = size_t(leaf - mAccel.firstLeaf);
            if (__builtin_expect(!mLazy->ready(i), 0)) makeReady(i);
        }
        return leaf;
    }
    const LeafT* probe(const nanovdb::Coord& c) const { return ready(mAcc.probeLeaf(c)); }
    /// Where a ready leaf's values are: the grid's node, or its lazily decoded copy.
    /// Leaf pointers stay the grid's (they index MarchAccel's tables).
    const LeafT* nodeOf(const LeafT* leaf) const {
        if constexpr (std::is_same_v<BuildT, float>)
            if (mLazy) return static_cast<const LeafT*>(mLazy->node(size_t(leaf - mAccel.firstLeaf)));
        return leaf;
    }
    /// The 8 corners of the cell at c; leaf: the leaf holding c, or null.
    void fetchCell(const nanovdb::Coord& c, const LeafT* leaf, double v[8]) const {
        if (leaf && (c[0] & 7) != 7 && (c[1] & 7) != 7 && (c[2] & 7) != 7) {
            const uint32_t o = LeafT::CoordToOffset(c);
            constexpr uint32_t X = 64, Y = 8, Z = 1;
            const uint32_t off[8] = {o, o + Z, o + Y, o + Y + Z, o + X, o + X + Z, o + X + Y, o + X + Y + Z};
            const LeafT* node = nodeOf(leaf);
            for (int i = 0; i < 8; ++i) v[i] = double(node->getValue(off[i])) * mInvVs;
            return;
        }
        if (leaf) { // a cell on the leaf's + faces: corners in the neighbours MarchAccel found
            const auto* nb = mAccel.neighbours(leaf);
            const uint32_t lx = uint32_t(c[0] & 7), ly = uint32_t(c[1] & 7), lz = uint32_t(c[2] & 7);
            for (int i = 0; i < 8; ++i) {
                const uint32_t x = lx + uint32_t((i >> 2) & 1), y = ly + uint32_t((i >> 1) & 1), z = lz + uint32_t(i & 1);
                const uint32_t b = ((x >> 3) << 2) | ((y >> 3) << 1) | (z >> 3);
                const uint32_t off = ((x & 7) << 6) | ((y & 7) << 3) | (z & 7);
                v[i] = double(blockValue(leaf, nb, b, off)) * mInvVs;
            }
            return;
        }
        gather<2>(c, v, mInvVs); // same corner order: (dx << 2) | (dy << 1) | dz
    }

    /// The 8 corners of the cell at c (voxels) as 4 pairs along z: V[k] holds the
    /// corners (dx, dy, 0) and (dx, dy, 1), k = 2 dx + dy, i.e. fetchCell's v[2k],
    /// v[2k + 1]. Float cells whose z pairs lie in one leaf are 2-float loads.
    DMAP_HOT void fetchCellPairs(const nanovdb::Coord& c, const LeafT* leaf, __m128d V[4]) const {
        const __m128d s = _mm_set1_pd(mInvVs);
        if constexpr (std::is_same_v<BuildT, float>) {
            auto load2 = [](const float* q) { // 8 bytes (may_alias), widened
                return _mm_cvtps_pd(_mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(q))));
            };
            const uint32_t lx = uint32_t(c[0] & 7), ly = uint32_t(c[1] & 7), lz = uint32_t(c[2] & 7);
            if (leaf && lz == 7) { // on the leaf's + z face: each pair straddles into the +z neighbours
                const auto* nb = mAccel.neighbours(leaf);
                for (uint32_t k = 0; k < 4; ++k) {
                    const uint32_t x = lx + (k >> 1), y = ly + (k & 1);
                    const uint32_t b = ((x >> 3) << 2) | ((y >> 3) << 1), off = ((x & 7) << 6) | ((y & 7) << 3);
                    V[k] = _mm_mul_pd(_mm_set_pd(double(blockValue(leaf, nb, b | 1, off)), double(blockValue(leaf, nb, b, off | 7))), s);
                }
                return;
            }
            if (leaf) {
                const float* q = nodeOf(leaf)->data()->mValues;
                if (lx != 7 && ly != 7) {
                    const uint32_t o = LeafT::CoordToOffset(c);
                    V[0] = _mm_mul_pd(load2(q + o), s);
                    V[1] = _mm_mul_pd(load2(q + o + 8), s);
                    V[2] = _mm_mul_pd(load2(q + o + 64), s);
                    V[3] = _mm_mul_pd(load2(q + o + 72), s);
                    return;
                }
                const auto* nb = mAccel.neighbours(leaf); // on the leaf's + x or y face
                for (uint32_t k = 0; k < 4; ++k) {
                    const uint32_t x = lx + (k >> 1), y = ly + (k & 1);
                    const uint32_t b = ((x >> 3) << 2) | ((y >> 3) << 1);
                    const uint32_t off = ((x & 7) << 6) | ((y & 7) << 3) | lz;
                    if (b == 0) V[k] = load2(q + off);
                    else if (nb[b].leaf >= 0) V[k] = load2(nodeAt(nb[b].leaf)->data()->mValues + off);
                    else V[k] = _mm_set1_pd(double(nb[b].tile));
                    V[k] = _mm_mul_pd(V[k], s);
                }
                return;
            }
        }
        if constexpr (std::is_same_v<BuildT, nanovdb::Fp8>) {
            if (leaf && (c[0] & 7) != 7 && (c[1] & 7) != 7 && (c[2] & 7) != 7) { // fetchCell's first case, inline
                const auto* d = leaf->data();
                const float q = d->mQuantum, m = d->mMinimum;
                const uint32_t o = LeafT::CoordToOffset(c);
                const uint32_t off[4] = {o, o + 8, o + 64, o + 72};
                for (int k = 0; k < 4; ++k) {
                    const uint8_t* p = d->mCode + off[k];
                    V[k] = _mm_mul_pd(_mm_set_pd(double(p[1] * q + m), double(p[0] * q + m)), s);
                }
                return;
            }
        }
        double v[8];
        fetchCell(c, leaf, v);
        for (int k = 0; k < 4; ++k) V[k] = _mm_set_pd(v[2 * k + 1], v[2 * k]);
    }

private:
    /// nodeOf() the leaf of index i (from firstLeaf).
    const LeafT* nodeAt(int32_t i) const {
        if constexpr (std::is_same_v<BuildT, float>)
            if (mLazy) return static_cast<const LeafT*>(mLazy->node(size_t(i)));
        return mAccel.firstLeaf + i;
    }
    __attribute__((noinline)) void makeReady(size_t i) const {
        mLazy->decode(i);
        const auto* nb = mAccel.neighbours(mAccel.firstLeaf + i);
        for (uint32_t b = 1; b < 8; ++b)
            if (nb[b].leaf >= 0) mLazy->decode(size_t(nb[b].leaf));
        mLazy->setReady(i);
    }

    /// Stored value at offset off of block b (MarchAccel::neighbours' numbering, 0: the
    /// leaf itself) of `leaf`, whose neighbour table is nb: a leaf's value or a tile's.
    float blockValue(const LeafT* leaf, const typename MarchAccel<BuildT>::Neighbour* nb, uint32_t b, uint32_t off) const {
        if (b == 0) return float(nodeOf(leaf)->getValue(off));
        return nb[b].leaf >= 0 ? float(nodeAt(nb[b].leaf)->getValue(off)) : nb[b].tile;
    }


    const GridT& mGrid;
    const MarchAccel<BuildT>& mAccel;
    AccT mAcc;
    LazyLeaves* mLazy; ///< shared by every thread's fetcher (decode() is thread-safe)
    double mInvVs;
};

} // namespace dmap::detail
