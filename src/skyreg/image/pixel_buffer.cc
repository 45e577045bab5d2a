#include "skyreg/image/pixel_buffer.h"

#include <sys/mman.h>

#include <cstdlib>
#include <mutex>
#include <vector>

namespace skyreg::image_internal {
namespace {

constexpr size_t kHugePage = size_t(2) << 20;
// Below this a buffer is not worth a huge page (and would waste most of one).
constexpr size_t kHugeThreshold = size_t(4) << 20;

size_t RoundUp(size_t bytes) { return (bytes + kHugePage - 1) / kHugePage * kHugePage; }

// Freed large buffers kept for the next image of the same size (see pixel_buffer.h): at most
// kMaxCached of them and kMaxCachedBytes in all.
constexpr size_t kMaxCached = 4;
constexpr size_t kMaxCachedBytes = size_t(512) << 20;

struct Cache {
  std::mutex mutex;
  std::vector<std::pair<void*, size_t>> buffers;  // (pointer, rounded bytes)
  size_t bytes = 0;
};

// Never destroyed: an Image freed during static destruction still finds it.
Cache& TheCache() {
  static Cache* cache = new Cache;
  return *cache;
}

}  // namespace

void* AllocatePixels(size_t bytes) {
  if (bytes < kHugeThreshold) return ::operator new(bytes);
  const size_t rounded = RoundUp(bytes);
  {
    Cache& cache = TheCache();
    std::lock_guard<std::mutex> lock(cache.mutex);
    for (size_t i = 0; i < cache.buffers.size(); ++i) {
      if (cache.buffers[i].second == rounded) {
        void* p = cache.buffers[i].first;
        cache.buffers.erase(cache.buffers.begin() + static_cast<long>(i));
        cache.bytes -= rounded;
        return p;
      }
    }
  }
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
    return;
  }
  const size_t rounded = RoundUp(bytes);
  {
    Cache& cache = TheCache();
    std::lock_guard<std::mutex> lock(cache.mutex);
    if (cache.buffers.size() < kMaxCached && cache.bytes + rounded <= kMaxCachedBytes) {
      cache.buffers.emplace_back(p, rounded);
      cache.bytes += rounded;
      return;
    }
  }
  std::free(p);
}

}  // namespace skyreg::image_internal

namespace skyreg {

void ReleasePixelPages(void* p, size_t bytes) noexcept {
  if (p == nullptr || bytes < image_internal::kHugeThreshold) return;
  // Large buffers start on a 2 MiB boundary and span RoundUp(bytes) (AllocatePixels).
  (void)madvise(p, image_internal::RoundUp(bytes), MADV_DONTNEED);
}

}  // namespace skyreg
