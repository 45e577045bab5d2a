// Fuzz targets for the catalogue readers (catalog/readers.h): SKYREG_FUZZ_FORMAT picks one of
// kstars, kstars_binary, hip1, hip2, tycho2, csv; "auto" goes through LoadCatalog's format
// detection.
#include <cstdint>

#include "skyreg/catalog/catalog.h"
#include "skyreg/catalog/readers.h"
#include "eval/fuzz/fuzz_input.h"

#ifndef SKYREG_FUZZ_FORMAT
#define SKYREG_FUZZ_FORMAT auto
#endif
#define SKYREG_FUZZ_STR2(x) #x
#define SKYREG_FUZZ_STR(x) SKYREG_FUZZ_STR2(x)

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace skyreg;
  const std::string format = SKYREG_FUZZ_STR(SKYREG_FUZZ_FORMAT);
  const auto path = fuzz::WriteInput(data, size, format == "csv" ? ".csv" : ".dat");
  fuzz::Guarded([&] {
    if (format == "kstars") {
      ReadKStarsText(path);
    } else if (format == "kstars_binary") {
      ReadKStarsBinary(path);
    } else if (format == "hip1") {
      ReadHipparcosMain(path);
    } else if (format == "hip2") {
      ReadHipparcos2(path);
    } else if (format == "tycho2") {
      ReadTycho2(path);
    } else if (format == "csv") {
      ReadStarCsv(path);
    } else {
      LoadCatalog(path, CatalogFormat::kAuto);
    }
  });
  return 0;
}
