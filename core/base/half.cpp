#include "core/base/half.h"

#include <Imath/half.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace dmap {
namespace {

#if defined(__x86_64__) && !defined(__clang__)
__attribute__((target("f16c"))) void floatsToHalfF16c(const float* s, size_t stride, uint16_t* d, size_t n) {
    size_t i = 0;
    for (; i + 4 <= n; i += 4, s += 4 * stride) {
        const __m128 v = _mm_set_ps(s[3 * stride], s[2 * stride], s[stride], s[0]);
        _mm_storel_epi64(reinterpret_cast<__m128i*>(d + i), _mm_cvtps_ph(v, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC));
    }
    for (; i < n; ++i, s += stride) d[i] = _cvtss_sh(*s, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
}
#endif


} // namespace

void floatsToHalf(const float* src, size_t stride, uint16_t* dst, size_t n) {
#if defined(__x86_64__) && !defined(__clang__) // (clang 14 cannot ask for "f16c": Imath's conversion there)
    static const bool f16c = __builtin_cpu_supports("f16c");
    if (f16c) {
        floatsToHalfF16c(src, stride, dst, n);
        return;
    }
#endif
    for (size_t i = 0; i < n; ++i) dst[i] = Imath::half(src[i * stride]).bits();
}

} // namespace dmap
