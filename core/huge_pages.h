// huge_pages.h: marking memory for transparent huge pages (THP is in madvise mode
// on Debian 12). On the benchmark VM a 4 KiB page costs ~11 us on first touch
// (2.8-3.0 ms/MiB, with warm or cold memory); huge pages 0.14 ms/MiB when the
// memory was freed moments ago, 1.7-2.0 ms/MiB once the host has taken it back
// (docs/performance.md). A 2 MiB range that already holds one 4 KiB page stays
// at 4 KiB pages: mark memory before its first touch, and start it on a huge page
// boundary.
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdint>

namespace dmap {

/// x86-64 transparent huge page (bytes).
constexpr uintptr_t kHugePageBytes = uintptr_t(2) << 20;

/// The first huge page boundary at or above address a.
inline uintptr_t hugePageCeil(uintptr_t a) { return (a + kHugePageBytes - 1) & ~(kHugePageBytes - 1); }

/// madvise(MADV_HUGEPAGE) on the whole huge pages inside [p, p + bytes); false if
/// there are none or the kernel refuses. Only a hint: without THP, pages stay 4 KiB.
inline bool adviseHugePages(const void* p, size_t bytes) {
    const uintptr_t lo = reinterpret_cast<uintptr_t>(p);
    const uintptr_t a = hugePageCeil(lo), b = (lo + bytes) & ~(kHugePageBytes - 1);
    return b > a && ::madvise(reinterpret_cast<void*>(a), b - a, MADV_HUGEPAGE) == 0;
}

} // namespace dmap
