// Memory for the builders' large arrays. On this kind of machine a fresh 4 KiB
// page costs a fault of 1-2 microseconds on first touch, which for a 200k
// triangle build is more than the building; so arrays of 2 MiB and more are
// 2 MiB aligned and ask Linux for transparent huge pages (madvise mode), one
// fault per 2 MiB. Elsewhere, or when refused, they are ordinary pages.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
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

struct LargeFree {
    void operator()(void* p) const { std::free(p); }
};

// Uninitialised storage for `n` objects of a trivially copyable and trivially
// destructible type (such objects begin their lifetime in it implicitly): for
// arrays every element of which is written before it is read, so that neither
// a zeroing pass nor the first touch of unused pages is paid for.
template <class T>
using LargeBuffer = std::unique_ptr<T[], LargeFree>;

template <class T>
LargeBuffer<T> allocate_uninitialised(size_t n) {
    static_assert(std::is_trivially_copyable_v<T> && std::is_trivially_destructible_v<T>);
    return LargeBuffer<T>(static_cast<T*>(allocate_large(n * sizeof(T))));
}

template <class T>
struct LargeAllocator {
    using value_type = T;
    LargeAllocator() = default;
    template <class U>
    LargeAllocator(const LargeAllocator<U>&) {}
    T* allocate(size_t n) { return static_cast<T*>(allocate_large(n * sizeof(T))); }
    void deallocate(T* p, size_t) { std::free(p); }
    // Default-initialises where std::allocator value-initialises: resize()
    // leaves trivial elements unwritten (no zeroing pass over fresh pages);
    // every LargeVector is filled completely after it is sized.
    template <class U>
    void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
    template <class U>
    bool operator==(const LargeAllocator<U>&) const { return true; }
};

// A fixed-size array of uninitialised elements in large_alloc storage, for
// outputs that are written in parallel at computed indices (BVH nodes): sized
// once, every element written by its producer, then possibly shrunk to what
// was used, which never moves or copies it.
template <class T>
class LargeArray {
public:
    LargeArray() = default;
    explicit LargeArray(size_t n) : data_(allocate_uninitialised<T>(n)), size_(n) {}
    size_t size() const { return size_; }
    bool empty() const { return size_ == 0; }
    T* data() { return data_.get(); }
    const T* data() const { return data_.get(); }
    T& operator[](size_t i) { return data_[i]; }
    const T& operator[](size_t i) const { return data_[i]; }
    T* begin() { return data(); }
    T* end() { return data() + size_; }
    const T* begin() const { return data(); }
    const T* end() const { return data() + size_; }
    // Keeps the first n elements (n <= size()); the rest of the storage stays
    // allocated but, never written, costs no memory.
    void shrink(size_t n) { size_ = n < size_ ? n : size_; }

private:
    LargeBuffer<T> data_;
    size_t size_ = 0;
};

// A std::vector whose storage comes from allocate_large and whose resize()
// does not zero trivial elements.
template <class T>
using LargeVector = std::vector<T, LargeAllocator<T>>;

}  // namespace canopy
