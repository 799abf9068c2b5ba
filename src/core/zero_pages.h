// core/zero_pages.h — a fixed-size array of zero-filled T on anonymous pages of its own (mmap).
// The kernel maps a page only when it is first written, so a buffer planned at start-up for the
// largest case (for example a frame-sized plane of which a run uses only the person's region)
// adds to the resident set only the pages a run writes; reading an unwritten element gives 0 (T's
// all-zero bit pattern: integers 0, floats +0). No allocation after allocate(); movable, not
// copyable.
#pragma once
#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <type_traits>
#include <utility>

namespace mtc {

template <class T>
class ZeroPages {
  static_assert(std::is_trivially_copyable<T>::value, "ZeroPages holds plain values");

 public:
  ZeroPages() = default;
  ~ZeroPages() { release(); }
  ZeroPages(const ZeroPages&) = delete;
  ZeroPages& operator=(const ZeroPages&) = delete;
  ZeroPages(ZeroPages&& o) noexcept : p_(o.p_), n_(o.n_) { o.p_ = nullptr, o.n_ = 0; }
  ZeroPages& operator=(ZeroPages&& o) noexcept {
    if (this != &o) {
      release();
      p_ = o.p_, n_ = o.n_;
      o.p_ = nullptr, o.n_ = 0;
    }
    return *this;
  }

  // N zero elements (N = 0: empty); false when the pages cannot be mapped (then empty).
  bool allocate(size_t n) {
    release();
    if (n == 0) return true;
    if (n > SIZE_MAX / sizeof(T)) return false;
    void* p = mmap(nullptr, n * sizeof(T), PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) return false;
    p_ = static_cast<T*>(p), n_ = n;
    return true;
  }
  void release() {
    if (p_) munmap(p_, n_ * sizeof(T));
    p_ = nullptr, n_ = 0;
  }

  T* data() { return p_; }
  const T* data() const { return p_; }
  size_t size() const { return n_; }
  bool empty() const { return n_ == 0; }
  T& operator[](size_t i) { return p_[i]; }
  const T& operator[](size_t i) const { return p_[i]; }
  T* begin() { return p_; }
  T* end() { return p_ + n_; }
  const T* begin() const { return p_; }
  const T* end() const { return p_ + n_; }

 private:
  T* p_ = nullptr;
  size_t n_ = 0;
};

// A std::allocator replacement for vectors of plain values whose storage is zero when handed out:
// blocks of kZeroPageAllocatorMinBytes or more come from their own anonymous pages (mmap), smaller
// ones from calloc. Value-initialising construct() (what vector::resize(n) calls) writes nothing,
// because the memory already holds T's all-zero bit pattern; so a vector resized at start-up to a
// buffer's largest planned size reads as zeros and adds to the resident set only the pages a run
// later writes (the same contents as std::allocator, without touching every byte up front).
constexpr size_t kZeroPageAllocatorMinBytes = size_t(64) << 10;

template <class T>
struct ZeroPageAllocator {
  static_assert(std::is_trivially_copyable<T>::value, "ZeroPageAllocator holds plain values");
  using value_type = T;
  ZeroPageAllocator() = default;
  template <class U>
  ZeroPageAllocator(const ZeroPageAllocator<U>&) {}

  T* allocate(size_t n) {
    if (n > SIZE_MAX / sizeof(T)) throw std::bad_alloc();
    const size_t bytes = n * sizeof(T);
    if (kUseMmap && bytes >= kZeroPageAllocatorMinBytes) {
      void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
      if (p == MAP_FAILED) throw std::bad_alloc();
      return static_cast<T*>(p);
    }
    void* p = std::calloc(n ? n : 1, sizeof(T));
    if (!p) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) {
    if (!p) return;
    if (kUseMmap && n * sizeof(T) >= kZeroPageAllocatorMinBytes)
      munmap(p, n * sizeof(T));
    else
      std::free(p);
  }
  // Value-initialisation: the storage is already zero (see above).
  template <class U>
  void construct(U*) {}
  template <class U, class A, class... Args>
  void construct(U* p, A&& a, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<A>(a), std::forward<Args>(args)...);
  }
  // Under AddressSanitizer every block comes from calloc, so ASan still checks image accesses.
#if defined(__SANITIZE_ADDRESS__)
  static constexpr bool kUseMmap = false;
#else
  static constexpr bool kUseMmap = true;
#endif
  template <class U>
  struct rebind {
    using other = ZeroPageAllocator<U>;
  };
};
template <class T, class U>
bool operator==(const ZeroPageAllocator<T>&, const ZeroPageAllocator<U>&) {
  return true;
}
template <class T, class U>
bool operator!=(const ZeroPageAllocator<T>&, const ZeroPageAllocator<U>&) {
  return false;
}

}  // namespace mtc
