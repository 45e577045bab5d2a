// skyreg/image/pixel_buffer.h: the allocator behind Image::pixels.
//
// Why by hand: a 4608 x 3702 float frame is 68 MB. Faulting that in as 4 KiB pages costs
// ~275 ms in the virtual machines we measured on (one trap to the hypervisor per page), more
// than the whole detection. Large buffers are therefore aligned to 2 MiB and marked
// MADV_HUGEPAGE (transparent huge pages in "madvise" mode, the Debian default), which cuts the
// faults 512-fold (the same 68 MB then takes ~15 ms to touch). Small buffers use plain new.
// Freed large buffers are kept (at most 4 and 512 MB in all, process-wide) and handed to the
// next allocation of the same rounded size: a batch of equal frames then reuses its buffers
// instead of having the kernel zero 68 MB of fresh pages per frame (~8 ms of CPU, 8 % of the
// per-frame cost in `skyreg batch`). The cost: up to that much memory stays allocated after
// the last image is freed.
// The allocator also default-initialises on resize(n) (no zero fill of pixels about to be
// overwritten); Image's constructor still fills explicitly.
#pragma once

#include <cstddef>
#include <new>
#include <utility>

namespace skyreg {

namespace image_internal {
// Allocates `bytes` (huge-page backed when large); never returns null (throws bad_alloc).
void* AllocatePixels(size_t bytes);
void FreePixels(void* p, size_t bytes) noexcept;
}  // namespace image_internal

// Hands the physical pages of a large pixel buffer (one from this allocator, `bytes` long)
// back to the system at once (madvise MADV_DONTNEED): resident memory drops by its size, and
// the buffer, when next used, reads as zeros and faults fresh pages like a new one. For a
// caller done with an image while the process has more to do (SolveFile after the detection:
// the pattern index and catalogue pages the solve touches would otherwise add to the image in
// the peak RSS); freeing alone would keep the pages in the cache above. Buffers below the
// huge-page threshold (plain new) are left alone.
void ReleasePixelPages(void* p, size_t bytes) noexcept;

template <typename T>
struct PixelAllocator {
  using value_type = T;
  PixelAllocator() = default;
  template <typename U>
  PixelAllocator(const PixelAllocator<U>&) {}  // NOLINT: implicit by the Allocator contract

  T* allocate(size_t n) { return static_cast<T*>(image_internal::AllocatePixels(n * sizeof(T))); }
  void deallocate(T* p, size_t n) noexcept { image_internal::FreePixels(p, n * sizeof(T)); }

  // Default-initialise (leave floats unset) instead of value-initialising to zero.
  template <typename U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }

  template <typename U>
  bool operator==(const PixelAllocator<U>&) const {
    return true;
  }
  template <typename U>
  bool operator!=(const PixelAllocator<U>&) const {
    return false;
  }
};

}  // namespace skyreg
