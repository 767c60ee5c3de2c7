#include "core/grid/lazy_leaves.h"

#include "core/base/huge_pages.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <sys/mman.h>

#include <cstring>
#include <new>
#include <stdexcept>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace dmap {

LazyLeaves::LazyLeaves(size_t leafCount, std::vector<uint64_t> signs, size_t nodeBytes, void* gridLeaves)
    : mSigns(std::move(signs)), mCount(leafCount), mNodeBytes(nodeBytes), mGridLeaves(static_cast<uint8_t*>(gridLeaves)),
      mNode(new const void*[leafCount]), mState(new std::atomic<uint8_t>[leafCount]),
      mReady(new std::atomic<uint8_t>[leafCount]) {
    if (mSigns.size() != leafCount * 8) throw std::logic_error("LazyLeaves: 8 sign words per leaf expected");
    for (size_t i = 0; i < leafCount; ++i) {
        mNode[i] = nullptr;
        mState[i].store(kTodo, std::memory_order_relaxed);
        mReady[i].store(0, std::memory_order_relaxed);
    }
    // Address space for every leaf, touched slot by slot: its own mapping, marked
    // for huge pages (the decoded leaves fill it densely from the start), starting
    // on a huge page boundary so that its first, most used pages are huge too.
    mArenaBytes = leafCount * nodeBytes;
    if (mArenaBytes) {
        mMapBytes = mArenaBytes + kHugePageBytes;
        void* m = ::mmap(nullptr, mMapBytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
        if (m == MAP_FAILED) throw std::bad_alloc();
        mMap = m;
        mArena = reinterpret_cast<uint8_t*>(hugePageCeil(reinterpret_cast<uintptr_t>(m)));
        adviseHugePages(mArena, mArenaBytes);
    }
}

LazyLeaves::~LazyLeaves() {
    if (mMap) ::munmap(mMap, mMapBytes);
}

void LazyLeaves::decodeSlow(size_t i) {
    for (;;) {
        uint8_t s = kTodo;
        if (mState[i].compare_exchange_strong(s, kBusy, std::memory_order_acq_rel)) {
            uint8_t* dst = mArena ? mArena + mNext.fetch_add(1, std::memory_order_relaxed) * mNodeBytes
                                  : mGridLeaves + i * mNodeBytes;
            try {
                fill(i, dst);
            } catch (...) { // (out of memory): waiting threads take it over, this one reports it
                mState[i].store(kTodo, std::memory_order_release);
                throw;
            }
            mNode[i] = dst;
            mState[i].store(kDone, std::memory_order_release);
            return;
        }
        if (s == kDone) return;
        while (mState[i].load(std::memory_order_acquire) == kBusy) { // another thread is writing it (one leaf)
#if defined(__SSE2__)
            _mm_pause();
#endif
        }
    }
}

void LazyLeaves::completeGrid(bool threaded) {
    auto one = [&](size_t i) {
        uint8_t* own = mGridLeaves + i * mNodeBytes;
        if (mState[i].load(std::memory_order_acquire) == kDone) {
            if (mNode[i] != own) std::memcpy(own, mNode[i], mNodeBytes);
        } else {
            fill(i, own);
            mState[i].store(kDone, std::memory_order_release);
        }
        mNode[i] = own;
    };
    if (threaded)
        tbb::parallel_for(tbb::blocked_range<size_t>(0, mCount, 64), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) one(i);
        });
    else
        for (size_t i = 0; i < mCount; ++i) one(i);
    if (mMap) ::munmap(mMap, mMapBytes);
    mMap = nullptr;
    mArena = nullptr;
}

size_t LazyLeaves::decodedCount() const {
    size_t n = 0;
    for (size_t i = 0; i < mCount; ++i) n += mState[i].load(std::memory_order_acquire) == kDone;
    return n;
}

} // namespace dmap
