// huge_pages.h: madvise(MADV_HUGEPAGE) on buffers dmap maps or allocates itself
// (the NanoVDB grid buffer, the lazy-leaf arena, the marcher's tables through
// HugePageAllocator). Debian 12 runs transparent huge
// pages in madvise mode; a 2 MiB range that already holds a 4 KiB page stays at
// 4 KiB pages, so mark memory before its first touch. Nothing here assumes how
// malloc lays out its heap.
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <vector>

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

/// std::allocator for large tables dmap fills itself: a block of an eighth of a huge
/// page or more is rounded up to whole huge pages, aligned and advised before its
/// first touch, so the kernel maps it 2 MiB at a time rather than one 4 KiB fault
/// at a time (a fault costs far more than clearing its page, so a huge page pays
/// off long before it is full); smaller blocks come from operator new.
template <class T>
struct HugePageAllocator {
    using value_type = T;
    HugePageAllocator() = default;
    template <class U>
    HugePageAllocator(const HugePageAllocator<U>&) noexcept {}

    T* allocate(size_t n) {
        const size_t bytes = n * sizeof(T);
        if (bytes < kMinBytes) return static_cast<T*>(::operator new(bytes));
        const size_t whole = size_t(hugePageCeil(bytes));
        void* p = std::aligned_alloc(kHugePageBytes, whole);
        if (!p) throw std::bad_alloc();
        adviseHugePages(p, whole);
        return static_cast<T*>(p);
    }
    void deallocate(T* p, size_t n) noexcept {
        if (n * sizeof(T) < kMinBytes) ::operator delete(p);
        else std::free(p);
    }
    static constexpr size_t kMinBytes = kHugePageBytes / 8;
    template <class U>
    bool operator==(const HugePageAllocator<U>&) const noexcept { return true; }
    template <class U>
    bool operator!=(const HugePageAllocator<U>&) const noexcept { return false; }
};

template <class T>
using HugeVector = std::vector<T, HugePageAllocator<T>>;

} // namespace dmap
