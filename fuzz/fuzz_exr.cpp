// EXR read-back (vdbio/exr_io.h): readExr, as the tests and tools read dmap's images.
#include "fuzz_util.h"
#include "vdbio/exr_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const auto p = dmap::fuzz::writeInput("in.exr", data, size);
    return dmap::fuzz::run([&] {
        const dmap::ExrContents c = dmap::readExr(p);
        for (const auto& [name, values] : c.channels)
            if (values.size() != size_t(c.width) * size_t(c.height)) std::abort();
    });
}
