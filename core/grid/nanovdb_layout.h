// nanovdb_layout.h: the NanoVDB version whose in-memory layout dmap writes and
// reads field by field (the direct .vdb reader builds nodes itself; the marcher
// reads leaf values and internal-node tables directly). A NanoVDB with another
// ABI may lay these out differently: the build stops here instead of writing
// grids that NanoVDB's own readers would misread.
#pragma once

#include <nanovdb/NanoVDB.h>

static_assert(NANOVDB_MAJOR_VERSION_NUMBER == 32 && NANOVDB_MINOR_VERSION_NUMBER == 4,
              "dmap writes NanoVDB 32.4 node layouts field by field (vdbio/vdb_direct.cpp, "
              "render/march.h); check them against this NanoVDB before changing this version");
