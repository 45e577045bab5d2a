// Fuzz target for the blind pattern index file (blind/pattern_index.h): Open() validates the
// mapped file; then every band's slots and records are walked through the accessors, which
// must re-check what they hand out (a corrupt body gives wrong patterns or InputError).
#include <cstdint>

#include "skyreg/blind/pattern_index.h"
#include "eval/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace skyreg;
  const auto path = fuzz::WriteInput(data, size, ".idx");
  fuzz::Guarded([&] {
    const PatternIndex index = PatternIndex::Open(path);
    for (size_t b = 0; b < index.band_count(); ++b) index.band(b);
    for (uint32_t i = 0; i < 16 && i < index.Info().catalog_star_count; ++i) index.StarXyz(i);
  });
  return 0;
}
