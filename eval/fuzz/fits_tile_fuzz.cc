// Fuzz targets for the tile codecs of tile-compressed FITS: one per compression type
// (SKYREG_FUZZ_FORMAT: rice, gzip1, gzip2, hcompress, plio, nocompress, bzip2). The input is
// not a file but one tile: three bytes choose the image (ZBITPIX from {8, 16, 32}, 1..64 columns,
// 1..32 rows, one tile), the rest are the tile's stored bytes, wrapped here in a valid
// tile-compressed header, so that every execution reaches the codec (a whole-file fuzzer spends
// most of its inputs on broken headers: image_fits does that). The answer must be an image or a
// skyreg::Error; HCOMPRESS_1, PLIO_1 and BZIP2_1 must always be refused (image/fits_tiles.cc).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "eval/fuzz/fuzz_input.h"
#include "skyreg/image/readers.h"

#ifndef SKYREG_FUZZ_FORMAT
#define SKYREG_FUZZ_FORMAT rice
#endif
#define SKYREG_FUZZ_STR2(x) #x
#define SKYREG_FUZZ_STR(x) SKYREG_FUZZ_STR2(x)

namespace {

void Card(std::string& header, const std::string& key, const std::string& value) {
  std::string card = key;
  card.resize(8, ' ');
  card += "= " + std::string(value.size() < 20 ? 20 - value.size() : 0, ' ') + value;
  card.resize(80, ' ');
  header += card;
}

std::string Quoted(const std::string& text) {
  std::string value = "'" + text;
  if (value.size() < 9) value.resize(9, ' ');
  return value + "'";
}

void EndBlock(std::string& bytes) {
  std::string end = "END";
  end.resize(80, ' ');
  bytes += end;
  bytes.resize((bytes.size() + 2879) / 2880 * 2880, ' ');
}

void Put32(std::string& bytes, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) bytes += static_cast<char>((v >> shift) & 0xff);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace skyreg;
  const std::string format = SKYREG_FUZZ_STR(SKYREG_FUZZ_FORMAT);
  if (size < 3) return 0;
  const int bitpix_choice[] = {8, 16, 32};
  const int zbitpix = bitpix_choice[data[0] % 3];
  const int width = 1 + data[1] % 64;
  const int height = 1 + data[2] % 32;
  const std::string tile(reinterpret_cast<const char*>(data + 3), size - 3);
  std::string type = "RICE_1";
  if (format == "gzip1") type = "GZIP_1";
  if (format == "gzip2") type = "GZIP_2";
  if (format == "hcompress") type = "HCOMPRESS_1";
  if (format == "plio") type = "PLIO_1";
  if (format == "nocompress") type = "NOCOMPRESS";
  if (format == "bzip2") type = "BZIP2_1";
  const bool raw = type == "NOCOMPRESS";  // the tile is UNCOMPRESSED_DATA (16-bit values)

  std::string file;
  Card(file, "SIMPLE", "T");
  Card(file, "BITPIX", "8");
  Card(file, "NAXIS", "0");
  Card(file, "EXTEND", "T");
  EndBlock(file);
  const size_t heap = tile.size();
  Card(file, "XTENSION", Quoted("BINTABLE"));
  Card(file, "BITPIX", "8");
  Card(file, "NAXIS", "2");
  Card(file, "NAXIS1", raw ? "16" : "8");
  Card(file, "NAXIS2", "1");
  Card(file, "PCOUNT", std::to_string(heap));
  Card(file, "GCOUNT", "1");
  Card(file, "TFIELDS", raw ? "2" : "1");
  Card(file, "TTYPE1", Quoted("COMPRESSED_DATA"));
  Card(file, "TFORM1", Quoted(raw ? "1PB(0)" : "1PB(" + std::to_string(heap) + ")"));
  if (raw) {
    Card(file, "TTYPE2", Quoted("UNCOMPRESSED_DATA"));
    Card(file, "TFORM2", Quoted("1PI(" + std::to_string(heap / 2) + ")"));
  }
  Card(file, "ZIMAGE", "T");
  Card(file, "ZTILE1", std::to_string(width));
  Card(file, "ZTILE2", std::to_string(height));
  Card(file, "ZCMPTYPE", Quoted(type));
  Card(file, "ZBITPIX", raw ? "16" : std::to_string(zbitpix));
  Card(file, "ZNAXIS", "2");
  Card(file, "ZNAXIS1", std::to_string(width));
  Card(file, "ZNAXIS2", std::to_string(height));
  if (type == "RICE_1") {
    Card(file, "ZNAME1", Quoted("BLOCKSIZE"));
    Card(file, "ZVAL1", "32");
    Card(file, "ZNAME2", Quoted("BYTEPIX"));
    Card(file, "ZVAL2", std::to_string(zbitpix / 8));
  }
  EndBlock(file);
  if (raw) {
    Put32(file, 0), Put32(file, 0);
    Put32(file, static_cast<uint32_t>(heap / 2)), Put32(file, 0);
  } else {
    Put32(file, static_cast<uint32_t>(heap)), Put32(file, 0);
  }
  file += tile;
  file.resize((file.size() + 2879) / 2880 * 2880, '\0');

  const auto path = fuzz::WriteInput(reinterpret_cast<const uint8_t*>(file.data()), file.size(),
                                     ".fits");
  bool read = false;
  fuzz::Guarded([&] {
    const Image image = image_internal::ReadFitsImage(path, 0);
    read = image.width == width && image.height == height;
  });
  if (read && (type == "HCOMPRESS_1" || type == "PLIO_1" || type == "BZIP2_1")) {
    std::fprintf(stderr, "fuzz: FINDING: %s was decoded, not refused\n", type.c_str());
    std::abort();
  }
  return 0;
}
