// nanoEncoding: NanoVDB only, apart from nano.cpp's OpenVDB conversion, so
// programs that never convert an OpenVDB grid do not link libopenvdb for it.
#include "core/grid/nano_handle.h"

#include "core/base/errors.h"

#include <nanovdb/NanoVDB.h>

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

} // namespace dmap
