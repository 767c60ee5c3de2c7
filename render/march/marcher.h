// render/march/marcher.h: Marcher, the walk of one ray through one grid from its
// start depth to the first zero of the trilinear field (the phases are in
// render/march.h). Every member function taking a Trace is instantiated twice:
// with NoTrace for renders, with StreamTrace for --debug-pixel.
#pragma once

#include "render/march/dda.h"
#include "render/march/fetch.h"
#include "render/march/trace.h"

namespace dmap::detail {

template <typename BuildT>
class Marcher {
public:
    using GridT = nanovdb::NanoGrid<BuildT>;
    using LeafT = typename GridT::TreeType::LeafNodeType;
    using LowerT = typename GridT::TreeType::Node1;
    using UpperT = typename GridT::TreeType::Node2;

    /// quantVoxels: worst-case error of the stored distances (voxels). Lazily
    /// decoded leaves: those of accel.lazy.
    Marcher(const GridT& grid, const MarchAccel<BuildT>& accel, double quantVoxels)
        : mCells(grid, accel), mGrid(grid), mAccel(accel), mInvVs(1.0 / grid.voxelSize()[0]), mQuant(quantVoxels) {}

    const GridT& grid() const { return mGrid; }

    /// The Equation 1 stencil at p (CellFetcher::stencil).
    void stencil(const Vec3d& p, double& f0, double fm[3], double fp[3]) const { mCells.stencil(p, f0, fm, fp); }
    /// The trilinear field (voxels) at an index-space point.
    double sample(const Vec3d& p) const { return mCells.sample(p); }

    /// Finds the first zero crossing of the trilinear field on [t0, t1] (world t).
    /// startSign 0: taken from the field at t0. trace: gets every step (trace.h).
    template <class Trace = NoTrace>
    bool march(const Vec3d& o, const Vec3d& d, double t0, double t1, int startSign, MarchHit& hit,
               Trace trace = Trace{}) const {
        Walk<Trace> w;
        begin(w, o, d, t0, t1, startSign, trace);
        while (w.phase == Phase::Stepping && nearStep(w)) {
        }
        return finish(w, hit);
    }

    /// march() (startSign 0, no trace) of n <= N rays at once: their distance steps
    /// next to the surface, one dependent chain of loads and square roots per ray,
    /// are interleaved so the chains overlap; then each ray goes on alone. Each
    /// result is march()'s, bit for bit.
    template <int N>
    void marchN(int n, const Vec3d o[], const Vec3d d[], const double t0[], const double t1[], MarchHit hit[],
                bool got[]) const {
        Walk<NoTrace> w[N];
        for (int i = 0; i < n; ++i) begin(w[i], o[i], d[i], t0[i], t1[i], 0, NoTrace{});
        for (bool any = true; any;) { // nearStep() is true exactly while the walk stays Stepping
            any = false;
            for (int i = 0; i < n; ++i)
                if (w[i].phase == Phase::Stepping) any |= nearStep(w[i]);
        }
        for (int i = 0; i < n; ++i) got[i] = finish(w[i], hit[i]);
    }

private:
    static constexpr double kRootTolVoxels = 1e-6; // == kRootToleranceVoxels (renderer.h)

    /// Per-ray constants.
    template <class Trace>
    struct RayState {
        Vec3d o, d;
        InvDir id;
        double perVoxel; ///< world t per voxel along the ray
        int s0;          ///< sign of the field where the ray starts
        long iterations;
        Trace trace;
    };
    /// Stepping: distance steps next to the surface; Cells: the near cell walk
    /// next; Full: the full march from t; Miss: done, no crossing.
    enum class Phase { Stepping, Cells, Miss, Full };
    /// One ray's march between its phases: march() = begin(), nearStep() while
    /// Stepping, finish().
    template <class Trace>
    struct Walk {
        RayState<Trace> r;
        double t = 0.0, t1 = 0.0, nudge = 0.0;
        nanovdb::Coord c;
        const LeafT* leaf = nullptr;
        Vec3d p;
        int k = 0; ///< distance steps taken
        Phase phase = Phase::Full;
    };

    template <class Trace>
    void begin(Walk<Trace>& w, const Vec3d& o, const Vec3d& d, double t0, double t1, int startSign,
               const Trace& trace) const {
        w.r = RayState<Trace>{o, d, InvDir(d), 1.0 / d.length(), 0, 0, trace};
        const Vec3d p0 = o + d * t0;
        const nanovdb::Coord c0(ifloor(p0[0]), ifloor(p0[1]), ifloor(p0[2]));
        const LeafT* leaf0 = mCells.probe(c0);
        w.r.s0 = startSign != 0 ? startSign : mCells.signAt(p0, c0, leaf0);
        w.nudge = kFaceNudgeVoxels * w.r.perVoxel;
        w.t = t0;
        w.t1 = t1;
        w.c = c0;
        w.leaf = leaf0;
        w.p = p0;
        w.k = 0;
        w.phase = leaf0 ? Phase::Stepping : Phase::Full; // in a tile: the full march
    }

    /// One distance step of the walk next to the surface (see nearCells); false
    /// when the steps are over (w.phase says what follows).
    template <class Trace>
    bool nearStep(Walk<Trace>& w) const {
        const nanovdb::Coord org = w.c & ~int(LeafT::MASK);
        const double st = cellStep(w.r, w.leaf, org, w.c, w.p, w.t);
        if (st < kMinSphereStepVoxels) {
            w.phase = Phase::Cells;
            return false;
        }
        w.t += st * w.r.perVoxel;
        if (w.t > w.t1) {
            w.phase = Phase::Miss;
            return false;
        }
        w.p = w.r.o + w.r.d * w.t;
        const nanovdb::Coord cn(ifloor(w.p[0]), ifloor(w.p[1]), ifloor(w.p[2]));
        if ((cn & ~int(LeafT::MASK)) != org) {
            w.leaf = mCells.probe(cn);
            if (!w.leaf) {
                w.phase = Phase::Full;
                return false;
            }
        }
        w.c = cn;
        if (++w.k >= kNearCells) {
            w.phase = Phase::Cells;
            return false;
        }
        return true;
    }

    /// The rest of the march after the distance steps: the near cell walk (Cells),
    /// then the full march: root and upper tiles leapt, lower nodes by marchLower.
    template <class Trace>
    bool finish(Walk<Trace>& w, MarchHit& hit) const {
        RayState<Trace>& r = w.r;
        const Vec3d &o = r.o, &d = r.d;
        const double t1 = w.t1, nudge = w.nudge;
        double t = w.t;
        if (w.phase == Phase::Miss) return false;
        if (w.phase == Phase::Cells) {
            switch (nearCells(r, t, t1, nudge, hit, w.c, w.leaf)) {
            case Near::Hit: return true;
            case Near::Miss: return false;
            case Near::Continue: break;
            }
        }
        while (t <= t1 && r.iterations < kMaxMarchIterations) {
            ++r.iterations;
            const Vec3d p = o + d * t;
            const nanovdb::Coord ijk(ifloor(p[0]), ifloor(p[1]), ifloor(p[2]));
            double tv;
            int dim;
            if (const LowerT* lower = lookUp(ijk, tv, dim)) {
                r.trace([&](std::ostream& os) {
                    os << "  node  t=" << t << " lower node " << lower->origin()[0] << "," << lower->origin()[1] << ","
                       << lower->origin()[2] << "\n";
                });
                double tOut;
                if (marchLower(*lower, r, t, t1, hit, tOut)) return true;
                t = std::max(tOut, t) + nudge;
                continue;
            }
            tv *= mInvVs;
            if (std::abs(tv) >= kMinLeapValueVoxels && signOf(tv) == r.s0) {
                const nanovdb::Coord lo(ijk[0] & ~(dim - 1), ijk[1] & ~(dim - 1), ijk[2] & ~(dim - 1));
                const Vec3d blo(lo[0], lo[1], lo[2]);
                const double te = boxExit(o, d, r.id, blo, blo + Vec3d(dim));
                r.trace([&](std::ostream& os) {
                    os << "  leap  t=" << t << " tile dim " << dim << " at " << lo[0] << "," << lo[1] << "," << lo[2]
                       << " value " << tv << " vox -> t=" << te << "\n";
                });
                t = std::max(te, t) + nudge;
                continue;
            }
            // A tile that cannot be leapt (near zero or of the other sign): cell by cell.
            const Vec3d lo(ijk[0], ijk[1], ijk[2]);
            const double te = std::max(boxExit(o, d, r.id, lo, lo + Vec3d(1.0)), t);
            if (solveCell(ijk, nullptr, r, t, te, hit)) return true;
            t = te + nudge;
        }
        return false;
    }

    /// The lower node holding ijk, or null and the value tv (stored units) and width
    /// dim of the root or upper tile holding it (root tiles and the gaps between them
    /// are upper-node aligned). The previous lookup's node needs no root lookup.
    const LowerT* lookUp(const nanovdb::Coord& ijk, double& tv, int& dim) const {
        const auto& root = mGrid.tree().root();
        tv = double(root.background());
        dim = int(UpperT::DIM);
        const bool sameLower = (ijk & ~int(LowerT::MASK)) == mLastLowerOrigin;
        const auto* tile = sameLower ? nullptr : root.probeTile(ijk);
        if (!tile && sameLower) return mLastLower;
        if (tile && tile->isChild()) {
            const UpperT* up = root.data()->getChild(tile);
            const uint32_t n = UpperT::CoordToOffset(ijk);
            if (up->data()->isChild(n)) {
                const LowerT* lower = up->data()->getChild(n);
                mLastLower = lower;
                mLastLowerOrigin = lower->origin();
                return lower;
            }
            tv = double(up->data()->getValue(n));
            dim = int(LowerT::DIM);
        } else if (tile) {
            tv = double(tile->value);
        }
        return nullptr;
    }

    /// Sign test, then the first zero of the cubic, in the cell at c entered at t
    /// and left at te. masked: the cell's bit in its leaf's mask is set, so a
    /// corner has the other sign.
    template <class Trace>
    DMAP_HOT bool solveCell(const nanovdb::Coord& c, const LeafT* leaf, RayState<Trace>& r, double t, double te, MarchHit& hit,
                   bool masked = false) const {
        __m128d V[4];
        mCells.fetchCellPairs(c, leaf, V);
        bool mixed = masked;
        if (!masked) {
            const int neg = _mm_movemask_pd(_mm_cmplt_pd(V[0], _mm_setzero_pd())) |
                            (_mm_movemask_pd(_mm_cmplt_pd(V[1], _mm_setzero_pd())) << 2) |
                            (_mm_movemask_pd(_mm_cmplt_pd(V[2], _mm_setzero_pd())) << 4) |
                            (_mm_movemask_pd(_mm_cmplt_pd(V[3], _mm_setzero_pd())) << 6);
            mixed = r.s0 > 0 ? neg != 0 : neg != 0xFF;
        }
        r.trace([&](std::ostream& os) {
            os << "  cell  t=" << t << " " << c[0] << "," << c[1] << "," << c[2]
               << (mixed ? " sign change" : " one sign") << " -> t=" << te << "\n";
        });
        if (!mixed) return false;
        const Vec3d p = r.o + r.d * t;
        double root;
        switch (cellCrossing(V, p - Vec3d(c[0], c[1], c[2]), r.d, te - t, r.s0, kRootTolVoxels * r.perVoxel, root)) {
        case Crossing::None: return false;
        case Crossing::AtEntry: hit = {t, p, r.s0}; return true;
        case Crossing::Inside: break;
        }
        hit = {t + root, r.o + r.d * (t + root), r.s0};
        r.trace([&](std::ostream& os) { os << "  hit   t=" << hit.t << " field there " << mCells.sample(hit.ijk) << " vox\n"; });
        return true;
    }

    /// Distance step (voxels) from p along the ray, given the stored distance dv at a
    /// lattice point v with pv = p - v: the trilinear field keeps the ray's sign in the
    /// open ball around v of radius R = sqrt(|dv|^2 - 3/4) (each corner value is a true
    /// distance, >= |dv| - |corner - v|, and the corner weights' squared offsets sum to
    /// at most 3/4 more than |q - v|^2), so the ray may advance to where it leaves that
    /// ball: the chord -b + sqrt(b^2 + R^2 - |pv|^2), b = pv . u (one square root;
    /// longer than R - |pv|). Less the encoding error and kStepMarginVoxels; <= 0 if
    /// dv has the other sign or p is outside the ball.
    template <class Trace>
    double safeStep(const RayState<Trace>& r, double dv, const Vec3d& pv) const {
        const double a = signOf(dv) == r.s0 ? std::abs(dv) - 2.0 * mQuant : -1.0;
        if (!(a > 0.0)) return -1.0;
        const double inside = a * a - 0.75 - pv.lengthSqr(); // R^2 - |pv|^2
        if (!(inside > 0.0)) return -1.0;
        const double b = pv.dot(r.d) * r.perVoxel;           // u = d / |d| (index space)
        return std::sqrt(b * b + inside) - b - kStepMarginVoxels;
    }

    /// safeStep() from lattice point v of `leaf` for p; traces steps of at least
    /// kMinSphereStepVoxels under `tag`.
    template <class Trace>
    double stepFrom(const RayState<Trace>& r, const LeafT* leaf, const nanovdb::Coord& v, const Vec3d& p, double t,
                    const char* tag) const {
        const double dv = double(mCells.nodeOf(leaf)->getValue(v)) * mInvVs;
        const double st = safeStep(r, dv, p - Vec3d(v[0], v[1], v[2]));
        r.trace([&](std::ostream& os) {
            if (st >= kMinSphereStepVoxels)
                os << "  " << tag << " t=" << t << " voxel " << v[0] << "," << v[1] << "," << v[2] << " d=" << dv
                   << " vox -> +" << st << " vox\n";
        });
        return st;
    }

    /// stepFrom() the voxel of `leaf` (origin org) nearest p, clamped into the leaf
    /// (any lattice point gives a valid bound; clamping keeps rays that enter
    /// through a face stepping).
    template <class Trace>
    double leafStep(const RayState<Trace>& r, const LeafT* leaf, const nanovdb::Coord& org, const Vec3d& p, double t,
                    const char* tag) const {
        auto near = [&](int a) { return std::max(org[a], std::min(org[a] + 7, ifloor(p[a] + 0.5))); };
        return stepFrom(r, leaf, nanovdb::Coord(near(0), near(1), near(2)), p, t, tag);
    }

    /// leafStep() for p in cell c of `leaf` (origin org): the voxel nearest p is c or
    /// c + 1 per axis (kept in the leaf), without rounding p again.
    template <class Trace>
    double cellStep(const RayState<Trace>& r, const LeafT* leaf, const nanovdb::Coord& org, const nanovdb::Coord& c,
                    const Vec3d& p, double t) const {
        auto near = [&](int a) { return std::min(org[a] + 7, c[a] + int(p[a] - c[a] >= 0.5)); };
        return stepFrom(r, leaf, nanovdb::Coord(near(0), near(1), near(2)), p, t, "near step");
    }

    enum class Near { Hit, Miss, Continue };

    /// The walk next to the surface (a start-depth raster puts most rays there):
    /// distance steps while the stored distance allows (nearStep), then this: a
    /// cell DDA across leaves (a leaf lookup only where it changes leaf), solving
    /// the cells whose bit is set, with none of the node and block set-up of the
    /// full march. Continue (t updated): a tile or kNearCells cells reached without
    /// a hit; the full march goes on from t. c, leaf: the cell at t and its leaf.
    template <class Trace>
    Near nearCells(RayState<Trace>& r, double& t, double t1, double nudge, MarchHit& hit, nanovdb::Coord c,
                   const LeafT* leaf) const {
        Dda<1> dda;
        dda.startAt(c, r.o, r.d, r.id);
        const uint64_t* mask = mAccel.cells(leaf, r.s0);
        for (int k = 0; k < kNearCells; ++k) {
            double tFace;
            const int a = dda.nextAxis(tFace);
            const double te = std::max(tFace, t);
            const uint32_t n = LeafT::CoordToOffset(c);
            if ((mask[n >> 6] >> (n & 63)) & 1) {
                if (solveCell(c, leaf, r, t, te, hit, true)) return Near::Hit;
            } else {
                r.trace([&](std::ostream& os) {
                    os << "  near cell " << c[0] << "," << c[1] << "," << c[2] << " clear -> t=" << te << "\n";
                });
            }
            t = te;
            if (t > t1) return Near::Miss;
            const int v = dda.advance(a);
            c = nanovdb::Coord(dda.cell[0], dda.cell[1], dda.cell[2]);
            if ((v & int(LeafT::MASK)) == (dda.stepOn(a) > 0 ? 0 : int(LeafT::MASK))) { // into the next leaf
                leaf = mCells.probe(c);
                if (!leaf) {
                    t += nudge;
                    return Near::Continue;
                }
                mask = mAccel.cells(leaf, r.s0);
            }
        }
        t += nudge;
        return Near::Continue;
    }

    /// A slot DDA over the 16^3 child slots (8^3 voxels each) of one lower node
    /// from t: a slot at distance k >= 2 from the nearest slot that is not clear
    /// leaps the box of slots within k - 1 of it; a clear slot at distance 1 is one
    /// DDA step; a slot that is not clear is marched cell by cell (marchBlock).
    /// false: no hit in the node; tOut is where the ray leaves it (or passes t1).
    template <class Trace>
    bool marchLower(const LowerT& node, RayState<Trace>& r, double t, double t1, MarchHit& hit, double& tOut) const {
        const nanovdb::Coord org = node.origin();
        const uint8_t* dist = mAccel.dist(&node, r.s0);
        const auto* data = node.data();
        Dda<8> dda;
        dda.template startIn<16>(org, r.o + r.d * t, r.o, r.d, r.id);
        const int* const s = dda.cell; // the slot
        double tEntry = t;
        long it = r.iterations;
        for (;;) {
            ++it;
            const uint32_t n = (uint32_t(s[0]) << 8) | (uint32_t(s[1]) << 4) | uint32_t(s[2]);
            const int k = dist[n];
            if (k >= 2) {
                // Leap the clear box of slots [s - (k-1), s + (k-1)] within the node, to
                // the slot beyond its exit face (next, on axis ax).
                double te = std::numeric_limits<double>::infinity();
                int ax = 0, next = 0;
                for (int a = 0; a < 3; ++a) {
                    if (dda.step[a] == 0) continue;
                    const int edge = dda.step[a] > 0 ? std::min(16, s[a] + k) : std::max(0, s[a] - (k - 1));
                    const double ta = (org[a] + 8.0 * edge - r.o[a]) * r.id.inv[a];
                    if (ta < te) {
                        te = ta;
                        ax = a;
                        next = edge - (dda.step[a] < 0);
                    }
                }
                te = std::max(te, tEntry);
                if (te > t1 || next < 0 || next > 15 || it >= kMaxMarchIterations) {
                    r.iterations = it;
                    tOut = te;
                    return false;
                }
                tEntry = te;
                dda.template locate<16>(org, r.o + r.d * te);
                dda.setCell(ax, next);
                continue;
            }
            double te;
            const int a = dda.nextAxis(te);
            if (k == 0) {
                const nanovdb::Coord so = org.offsetBy(8 * s[0], 8 * s[1], 8 * s[2]);
                const LeafT* leaf = data->isChild(n) ? mCells.ready(data->getChild(n)) : nullptr;
                r.iterations = it;
                if (marchBlock(so, leaf, r, std::max(tEntry, t), te, t1, hit)) return true;
                it = r.iterations;
            }
            tEntry = te;
            const int v = dda.advance(a);
            if (tEntry > t1 || unsigned(v) > 15u || it >= kMaxMarchIterations) {
                r.iterations = it;
                tOut = tEntry;
                return false;
            }
        }
    }

    /// One 8^3 block (a leaf, or a tile if leaf is null) entered at t and left at tB:
    /// distance steps, then a cell DDA over the block solving the cells whose bit is
    /// set (every cell of a tile).
    template <class Trace>
    bool marchBlock(const nanovdb::Coord& org, const LeafT* leaf, RayState<Trace>& r, double t, double tB, double t1,
                    MarchHit& hit) const {
        r.trace([&](std::ostream& os) {
            os << "  block t=" << t << (leaf ? " leaf " : " tile ") << org[0] << "," << org[1] << "," << org[2] << "\n";
        });
        const uint64_t* mask = leaf ? mAccel.cells(leaf, r.s0) : nullptr;
        if (leaf) {
            // Distance steps while the nearest voxel is in this leaf and far enough.
            for (;;) {
                const double st = leafStep(r, leaf, org, r.o + r.d * t, t, "step ");
                if (st < kMinSphereStepVoxels) break;
                t += st * r.perVoxel;
                if (t >= tB) return false;
            }
        }
        Dda<1> dda;
        dda.template startIn<8>(org, r.o + r.d * t, r.o, r.d, r.id);
        long it = r.iterations;
        for (;;) {
            ++it;
            double te;
            const int a = dda.nextAxis(te);
            te = std::max(te, t);
            const int cx = dda.cell[0], cy = dda.cell[1], cz = dda.cell[2];
            if (!mask || ((mask[cx] >> (cy * 8 + cz)) & 1)) {
                r.iterations = it;
                if (solveCell(org.offsetBy(cx, cy, cz), leaf, r, t, te, hit, mask != nullptr)) return true;
            }
            t = te;
            const bool inside = unsigned(dda.advance(a)) < 8u;
            if (!inside || t > t1 || it >= kMaxMarchIterations) {
                r.iterations = it;
                return false;
            }
        }
    }

    CellFetcher<BuildT> mCells;
    const GridT& mGrid;
    const MarchAccel<BuildT>& mAccel;
    /// The lower node the last lookup went through (one Marcher per thread and task).
    mutable const LowerT* mLastLower = nullptr;
    mutable nanovdb::Coord mLastLowerOrigin{std::numeric_limits<int>::min()};
    double mInvVs;
    double mQuant;
};

} // namespace dmap::detail
