// huge_pages.h: marking memory for transparent huge pages (THP is in madvise mode
// on Debian 12). On the benchmark VM the first touch of fresh 4 KiB pages costs
// ~2.5 ms/MiB; huge pages cut that by more than half (docs/performance.md).
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <new>
#include <vector>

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

/// Blocks at least this big get a mapping of their own (HugePageAllocator).
constexpr size_t kHugeAllocMinBytes = size_t(1) << 20;

/// bytes rounded up to whole huge pages, mapped 2 MiB-aligned and marked for
/// huge pages: no 4 KiB head or tail of the block faults page by page (on the
/// benchmark VM a 4 KiB fault costs ~14 us, a warm 2 MiB one ~0.15 ms).
/// Throws std::bad_alloc.
inline void* mapHugePages(size_t bytes) {
    const size_t len = (bytes + kHugePageBytes - 1) & ~size_t(kHugePageBytes - 1);
    void* m = ::mmap(nullptr, len + kHugePageBytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (m == MAP_FAILED) throw std::bad_alloc();
    const uintptr_t lo = reinterpret_cast<uintptr_t>(m);
    const uintptr_t a = (lo + kHugePageBytes - 1) & ~(kHugePageBytes - 1);
    if (a > lo) ::munmap(m, a - lo);
    if (lo + kHugePageBytes > a) ::munmap(reinterpret_cast<void*>(a + len), lo + kHugePageBytes - a);
    ::madvise(reinterpret_cast<void*>(a), len, MADV_HUGEPAGE);
    return reinterpret_cast<void*>(a);
}
/// Releases a block of mapHugePages(bytes).
inline void unmapHugePages(void* p, size_t bytes) {
    ::munmap(p, (bytes + kHugePageBytes - 1) & ~size_t(kHugePageBytes - 1));
}

/// std::allocator for big arrays: blocks of kHugeAllocMinBytes or more from
/// mapHugePages (zero-filled by the kernel), smaller ones from operator new.
template <class T>
struct HugePageAllocator {
    using value_type = T;
    HugePageAllocator() = default;
    template <class U>
    HugePageAllocator(const HugePageAllocator<U>&) noexcept {}
    T* allocate(size_t n) {
        if (n > size_t(-1) / sizeof(T)) throw std::bad_alloc();
        const size_t bytes = n * sizeof(T);
        return static_cast<T*>(bytes >= kHugeAllocMinBytes ? mapHugePages(bytes) : ::operator new(bytes));
    }
    void deallocate(T* p, size_t n) noexcept {
        const size_t bytes = n * sizeof(T);
        if (bytes >= kHugeAllocMinBytes) unmapHugePages(p, bytes);
        else ::operator delete(p);
    }
    template <class U>
    bool operator==(const HugePageAllocator<U>&) const noexcept { return true; }
    template <class U>
    bool operator!=(const HugePageAllocator<U>&) const noexcept { return false; }
};

/// A vector whose big blocks come from huge pages.
template <class T>
using HugeVector = std::vector<T, HugePageAllocator<T>>;

} // namespace dmap
