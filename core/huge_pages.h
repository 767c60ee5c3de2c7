// huge_pages.h: marking memory for transparent huge pages (THP is in madvise mode
// on Debian 12). On the benchmark VM the first touch of fresh 4 KiB pages costs
// ~2.5 ms/MiB; huge pages cut that by more than half (docs/performance.md).
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdint>

namespace dmap {

/// x86-64 transparent huge page (bytes).
constexpr uintptr_t kHugePageBytes = uintptr_t(2) << 20;

/// madvise(MADV_HUGEPAGE) on the whole huge pages inside [p, p + bytes); false if
/// there are none or the kernel refuses. Only a hint: without THP, pages stay 4 KiB.
inline bool adviseHugePages(const void* p, size_t bytes) {
    const uintptr_t lo = reinterpret_cast<uintptr_t>(p);
    const uintptr_t a = (lo + kHugePageBytes - 1) & ~(kHugePageBytes - 1), b = (lo + bytes) & ~(kHugePageBytes - 1);
    return b > a && ::madvise(reinterpret_cast<void*>(a), b - a, MADV_HUGEPAGE) == 0;
}

} // namespace dmap
