#include "skyreg/image/pixel_buffer.h"

#include <sys/mman.h>

#include <cstdlib>

namespace skyreg::image_internal {
namespace {

constexpr size_t kHugePage = size_t(2) << 20;
// Below this a buffer is not worth a huge page (and would waste most of one).
constexpr size_t kHugeThreshold = size_t(4) << 20;

size_t RoundUp(size_t bytes) { return (bytes + kHugePage - 1) / kHugePage * kHugePage; }

}  // namespace

void* AllocatePixels(size_t bytes) {
  if (bytes < kHugeThreshold) return ::operator new(bytes);
  const size_t rounded = RoundUp(bytes);
  void* p = std::aligned_alloc(kHugePage, rounded);
  if (p == nullptr) throw std::bad_alloc();
  // Advice only: when the kernel has THP disabled this fails harmlessly.
  (void)madvise(p, rounded, MADV_HUGEPAGE);
  return p;
}

void FreePixels(void* p, size_t bytes) noexcept {
  if (p == nullptr) return;
  if (bytes < kHugeThreshold) {
    ::operator delete(p);
  } else {
    std::free(p);
  }
}

}  // namespace skyreg::image_internal
