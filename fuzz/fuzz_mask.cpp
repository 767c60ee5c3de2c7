// Masks (vdbio/mask_io.h): the file as `dmap convert x.EXT` reads it; EXT is
// DMAP_FUZZ_MASK_EXT, one target each:
//   nii, nii.gz, nrrd: the input is the file;
//   nhdr: a detached NRRD header; the input's bytes after its first "\n\n\n" (or
//     none) are the data file "data.raw" the header may name;
//   raw: the first 6 bytes are the dimensions (3 x uint16, taken as 1 + (d - 1) % 64) and the
//     type (u8, u16, f32 by the 7th byte), the rest is the file.
#include "fuzz_util.h"
#include "vdbio/mask_io.h"

#include <cstring>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string ext = DMAP_FUZZ_MASK_EXT;
    dmap::MaskSource src;
    if (ext == "nhdr") {
        const std::string in(reinterpret_cast<const char*>(data), size);
        const size_t cut = in.find("\n\n\n");
        const std::string head = in.substr(0, cut), rest = cut == std::string::npos ? "" : in.substr(cut + 3);
        dmap::fuzz::writeInput("data.raw", reinterpret_cast<const uint8_t*>(rest.data()), rest.size());
        src.path = dmap::fuzz::writeInput("in.nhdr", reinterpret_cast<const uint8_t*>(head.data()), head.size());
    } else if (ext == "raw") {
        if (size < 7) return 0;
        uint16_t d[3];
        std::memcpy(d, data, sizeof d);
        for (int a = 0; a < 3; ++a) src.rawDims[a] = d[a] == 0 ? 1 : 1 + (int(d[a]) - 1) % 64;
        static const char* kTypes[] = {"u8", "u16", "f32"};
        src.rawType = kTypes[data[6] % 3];
        src.path = dmap::fuzz::writeInput("in.raw", data + 7, size - 7);
    } else {
        src.path = dmap::fuzz::writeInput("in." + ext, data, size);
    }
    return dmap::fuzz::run([&] {
        const dmap::MaskVolume v = dmap::readMaskVolume(src);
        if (v.values.size() != size_t(v.dims[0]) * size_t(v.dims[1]) * size_t(v.dims[2])) std::abort();
    });
}
