// half.h: float -> half (IEEE binary16) conversion of strided arrays.
#pragma once

#include <cstddef>
#include <cstdint>

namespace dmap {

/// Half bits of n floats `stride` apart, rounded to nearest even: Imath::half's
/// conversion, with the F16C instruction Imath itself uses when built for it
/// where the CPU has one (checked at run time), 4 values per instruction.
void floatsToHalf(const float* src, size_t stride, uint16_t* dst, size_t n);

} // namespace dmap
