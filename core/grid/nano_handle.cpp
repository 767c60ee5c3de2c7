// nanoEncoding: NanoVDB only, apart from nano.cpp's OpenVDB conversion, so
// programs that never convert an OpenVDB grid do not link libopenvdb for it.
#include "core/grid/nano_handle.h"

#include "core/base/errors.h"

#include <nanovdb/NanoVDB.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>
#include <cstring>
#include <sstream>
#include <string>

namespace dmap {

Encoding nanoEncoding(const NanoHandle& h) {
    const auto* meta = h.gridMetaData();
    if (meta) {
        switch (meta->gridType()) {
        case nanovdb::GridType::Float: return Encoding::Float;
        case nanovdb::GridType::Fp16: return Encoding::Fp16;
        case nanovdb::GridType::Fp8: return Encoding::Fp8;
        default: break;
        }
    }
    throw UserError(std::string("NanoVDB grid has value type ") +
                    (meta ? nanovdb::toStr(meta->gridType()) : "unknown") +
                    "; dmap reads float, Fp16 and Fp8 distance grids");
}

double nanoBackground(const NanoHandle& h) {
    if (const auto* g = h.grid<float>()) return g->tree().root().background();
    if (const auto* g = h.grid<nanovdb::Fp16>()) return g->tree().root().background();
    if (const auto* g = h.grid<nanovdb::Fp8>()) return g->tree().root().background();
    return 0.0;
}

size_t firstNonFinite(const float* v, size_t n) {
    // Exponent bits all set: NaN or infinity. Branch-free over blocks of 64 values.
    for (size_t b = 0; b < n; b += 64) {
        const size_t e = std::min(n, b + 64);
        uint32_t any = 0;
        for (size_t i = b; i < e; ++i) {
            uint32_t u;
            std::memcpy(&u, &v[i], 4);
            any |= uint32_t((u & 0x7f800000u) == 0x7f800000u);
        }
        if (any)
            for (size_t i = b; i < e; ++i)
                if (!std::isfinite(v[i])) return i;
    }
    return n;
}

namespace {

std::string at(const char* what, double v, const nanovdb::Coord& c) {
    std::ostringstream s;
    s << what << " " << v << " at voxel (" << c[0] << ", " << c[1] << ", " << c[2] << ")";
    return s.str();
}

template <class BuildT>
std::string nonFiniteIn(const nanovdb::NanoGrid<BuildT>& grid) {
    const auto& tree = grid.tree();
    const auto& root = tree.root();
    if (!std::isfinite(root.background())) return at("background", root.background(), nanovdb::Coord(0));
    for (uint32_t i = 0; i < root.tileCount(); ++i) {
        const auto* t = root.data()->tile(i);
        if (!t->isChild() && !std::isfinite(t->value)) return at("root tile value", t->value, t->origin());
    }
    auto internal = [](const auto* node) -> std::string {
        for (uint32_t n = 0; n < node->SIZE; ++n)
            if (!node->data()->isChild(n) && !std::isfinite(node->data()->getValue(n)))
                return at("tile value", node->data()->getValue(n), node->offsetToGlobalCoord(n));
        return {};
    };
    for (uint32_t i = 0; i < tree.nodeCount(2); ++i)
        if (auto m = internal(tree.template getFirstNode<2>() + i); !m.empty()) return m;
    for (uint32_t i = 0; i < tree.nodeCount(1); ++i)
        if (auto m = internal(tree.template getFirstNode<1>() + i); !m.empty()) return m;
    const auto* leaves = tree.template getFirstNode<0>();
    for (uint32_t i = 0; i < tree.nodeCount(0); ++i) {
        const auto& leaf = leaves[i];
        if constexpr (std::is_same_v<BuildT, float>) {
            const size_t k = firstNonFinite(leaf.data()->mValues, 512);
            if (k < 512) return at("value", leaf.data()->mValues[k], leaf.offsetToGlobalCoord(uint32_t(k)));
        } else {
            const auto* d = leaf.data();
            if (!std::isfinite(d->mMinimum) || !std::isfinite(d->mQuantum))
                return at("leaf quantisation (minimum or quantum)", std::isfinite(d->mMinimum) ? d->mQuantum : d->mMinimum, leaf.origin());
        }
    }
    return {};
}

} // namespace

std::string nonFiniteMessage(const std::string& file, const std::string& grid, const std::string& what) {
    return file + ": " + (grid.empty() ? std::string("a grid") : "grid \"" + grid + "\"") + " stores the non-finite " + what +
           "; a distance map holds finite distances (the file is damaged or was written with NaN/Inf)";
}

std::string describeNonFinite(const NanoHandle& h) {
    if (const auto* g = h.grid<float>()) return nonFiniteIn(*g);
    if (const auto* g = h.grid<nanovdb::Fp16>()) return nonFiniteIn(*g);
    if (const auto* g = h.grid<nanovdb::Fp8>()) return nonFiniteIn(*g);
    return {};
}

} // namespace dmap
