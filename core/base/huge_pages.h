// huge_pages.h: madvise(MADV_HUGEPAGE) on buffers dmap maps or allocates itself
// (the NanoVDB grid buffer, the lazy-leaf arena). Debian 12 runs transparent huge
// pages in madvise mode; a 2 MiB range that already holds a 4 KiB page stays at
// 4 KiB pages, so mark memory before its first touch. Nothing here assumes how
// malloc lays out its heap.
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
