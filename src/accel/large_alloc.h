// Memory for the builders' large arrays. On this kind of machine a fresh 4 KiB
// page costs a fault of 1-2 microseconds on first touch, which for a 200k
// triangle build is more than the building; so arrays of 2 MiB and more are
// 2 MiB aligned and ask Linux for transparent huge pages (madvise mode), one
// fault per 2 MiB. Elsewhere, or when refused, they are ordinary pages.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <new>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace canopy {

inline void* allocate_large(size_t bytes) {
    constexpr size_t kHuge = size_t(2) << 20;
    if (bytes == 0) bytes = 1;
    void* p = nullptr;
    if (bytes >= kHuge) {
        p = std::aligned_alloc(kHuge, (bytes + kHuge - 1) / kHuge * kHuge);
#if defined(__linux__) && defined(MADV_HUGEPAGE)
        if (p) madvise(p, bytes, MADV_HUGEPAGE);
#endif
    } else {
        p = std::aligned_alloc(64, (bytes + 63) / 64 * 64);
    }
    if (!p) throw std::bad_alloc();
    return p;
}

template <class T>
struct LargeAllocator {
    using value_type = T;
    LargeAllocator() = default;
    template <class U>
    LargeAllocator(const LargeAllocator<U>&) {}
    T* allocate(size_t n) { return static_cast<T*>(allocate_large(n * sizeof(T))); }
    void deallocate(T* p, size_t) { std::free(p); }
    template <class U>
    bool operator==(const LargeAllocator<U>&) const { return true; }
};

// A std::vector whose storage comes from allocate_large.
template <class T>
using LargeVector = std::vector<T, LargeAllocator<T>>;

}  // namespace canopy
