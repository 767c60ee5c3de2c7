// .vdb (vdbio/vdb_direct.h, vdbio/vdb_file.h): the direct reader as `dmap render`
// calls it (lazy leaves, then every leaf decoded), and OpenVDB's reader as
// `dmap info` and render's fallback call it.
#include "fuzz_util.h"
#include "vdbio/vdb_direct.h"
#include "vdbio/vdb_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const auto p = dmap::fuzz::writeInput("in.vdb", data, size);
    dmap::fuzz::run([&] {
        if (auto grids = dmap::readVdbDirect(p, false, true))
            for (auto& g : *grids)
                if (g.lazy) g.lazy->completeGrid(false);
    });
    dmap::fuzz::run([&] {
        for (const auto& g : dmap::readVdb(p)) {
            volatile auto n = g->activeVoxelCount() + g->memUsage();
            (void)n;
        }
    });
    return 0;
}
