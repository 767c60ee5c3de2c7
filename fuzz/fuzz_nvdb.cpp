// .nvdb (vdbio/nvdb_file.h): readNvdb, then what info and the renderer do with a
// grid it accepts: metadata, NanoVDB accessors over the grid's bounds and every
// node, values through each leaf.
#include "fuzz_util.h"
#include "core/grid/nano_handle.h"
#include "vdbio/nvdb_file.h"

#include <nanovdb/NanoVDB.h>

namespace {

template <class BuildT> void touch(const dmap::NanoHandle& h) {
    const auto* g = h.grid<BuildT>();
    if (!g) std::abort();
    const auto& tree = g->tree();
    volatile float sink = tree.background();
    auto acc = g->getAccessor();
    const auto bbox = g->indexBBox();
    if (!bbox.empty()) {
        for (int c = 0; c < 8; ++c) {
            const nanovdb::Coord ijk(c & 1 ? bbox.max()[0] : bbox.min()[0], c & 2 ? bbox.max()[1] : bbox.min()[1],
                                     c & 4 ? bbox.max()[2] : bbox.min()[2]);
            sink = acc.getValue(ijk);
            if (const auto* leaf = acc.probeLeaf(ijk)) sink = leaf->getValue(0);
        }
    }
    const auto* leaf = tree.getFirstLeaf();
    for (uint32_t i = 0; i < tree.nodeCount(0); ++i) {
        sink = leaf[i].getValue(511);
        sink = acc.getValue(leaf[i].origin());
    }
    const auto* lower = tree.getFirstLower();
    for (uint32_t i = 0; i < tree.nodeCount(1); ++i) sink = acc.getValue(lower[i].origin().offsetBy(127));
    (void)sink;
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const auto p = dmap::fuzz::writeInput("in.nvdb", data, size);
    return dmap::fuzz::run([&] {
        for (const auto& h : dmap::readNvdb(p)) {
            const auto* m = h.gridMetaData();
            volatile size_t n = std::string(m->shortGridName()).size() + std::string(nanovdb::toStr(m->gridType())).size() +
                                std::string(nanovdb::toStr(m->gridClass())).size();
            (void)n;
            switch (dmap::nanoEncoding(h)) {
            case dmap::Encoding::Float: touch<float>(h); break;
            case dmap::Encoding::Fp16: touch<nanovdb::Fp16>(h); break;
            case dmap::Encoding::Fp8: touch<nanovdb::Fp8>(h); break;
            default: std::abort();
            }
        }
    });
}
