// Fuzz targets for the image readers: one per format (SKYREG_FUZZ_FORMAT picks it at build time:
// fits, png, tiff, jpeg, raw, any). Each reads the input as that format's file; "fits" also reads
// the header and the solve hints from it; "any" goes through ReadImage's format detection.
#include <cstdint>

#include "eval/fuzz/fuzz_input.h"
#include "skyreg/image/image_io.h"
#include "skyreg/image/readers.h"
#include "skyreg/solve/hints.h"

#ifndef SKYREG_FUZZ_FORMAT
#define SKYREG_FUZZ_FORMAT any
#endif
#define SKYREG_FUZZ_STR2(x) #x
#define SKYREG_FUZZ_STR(x) SKYREG_FUZZ_STR2(x)

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace skyreg;
  const std::string format = SKYREG_FUZZ_STR(SKYREG_FUZZ_FORMAT);
  const auto path = fuzz::WriteInput(data, size, "." + format);
  if (size == 0) return 0;  // the readers' callers refuse empty files first (ReadImage)
  fuzz::Guarded([&] {
    if (format == "fits") {
      image_internal::ReadFitsImage(path, 0);
    } else if (format == "png") {
      image_internal::ReadPngImage(path);
    } else if (format == "tiff") {
      image_internal::ReadTiffImage(path);
    } else if (format == "jpeg") {
      image_internal::ReadJpegImage(path);
    } else if (format == "raw") {
      image_internal::ReadRawImage(path, RawMode::kSuperPixel);
    } else {
      ReadImageOptions options;
      options.ignore_extension = true;
      ReadImage(path, options);
    }
  });
  if (format == "fits") {
    fuzz::Guarded([&] {
      const FitsHeader header = ReadFitsHeader(path, 0);
      for (const FitsKeyword& k : header.keywords()) {
        header.GetDouble(k.key);
        header.GetInt(k.key);
        header.GetBool(k.key);
      }
      HintsFromFitsHeader(header, path.string());
    });
  }
  return 0;
}
