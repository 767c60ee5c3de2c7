#include "core/grid/encoding.h"

#include "core/base/errors.h"

#include <cmath>
#include <string>

namespace dmap {

Encoding parseEncoding(const std::string& n, const std::string& where) {
    if (n == "float") return Encoding::Float;
    if (n == "half") return Encoding::Half;
    if (n == "fp16") return Encoding::Fp16;
    if (n == "fp8") return Encoding::Fp8;
    throw UserError(where + " \"" + n + "\" is unknown; valid encodings are float, half (.vdb), fp16, fp8 (.nvdb)");
}

const char* toString(Encoding e) {
    switch (e) {
    case Encoding::Float: return "float";
    case Encoding::Half: return "half";
    case Encoding::Fp16: return "fp16";
    case Encoding::Fp8: return "fp8";
    }
    return "?";
}

bool isNanoOnly(Encoding e) { return e == Encoding::Fp16 || e == Encoding::Fp8; }

double errorBoundVoxels(Encoding e, double w, double vs) {
    // Decoding in float adds a few ulps of the largest magnitude (the background).
    const double decode = 4.0 * std::ldexp(1.0, -24) * w;
    switch (e) {
    case Encoding::Float: return std::ldexp(1.0, -24) * w;
    case Encoding::Half: return std::ldexp(1.0, -11) * w + std::ldexp(1.0, -25) / vs + decode;
    case Encoding::Fp16: return w / 65535.0 + decode;
    case Encoding::Fp8: return w / 255.0 + decode;
    }
    return 0;
}

void checkEncodingRange(Encoding e, double background) {
    if (e == Encoding::Half && !(background < 65504.0))
        throw UserError("encoding half cannot store a band of " + std::to_string(background) +
                        " world units (half floats stop at 65504); use float or fp16, or a smaller "
                        "voxel size or half-width");
}

} // namespace dmap
