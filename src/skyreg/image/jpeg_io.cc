// The libjpeg facade: JPEG reading. jpeglib.h stays in this file.
#include <algorithm>
#include <csetjmp>
#include <cstdio>
#include <memory>
#include <vector>
// jpeglib.h needs FILE and size_t declared first.
#include <jpeglib.h>
#include <jerror.h>

#include "skyreg/image/readers.h"
#include "skyreg/util/luminance.h"

namespace skyreg::image_internal {
namespace {

struct JpegErrors {
  jpeg_error_mgr manager;  // first member: libjpeg casts the pointer back
  std::jmp_buf jump;
  char error[JMSG_LENGTH_MAX];
  char warning[JMSG_LENGTH_MAX];
};

void JpegErrorExit(j_common_ptr cinfo) {
  auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
  cinfo->err->format_message(cinfo, errors->error);
  std::longjmp(errors->jump, 1);
}

// Warnings (level < 0) such as "Premature end of JPEG file" mean damaged data: keep the first.
void JpegEmitMessage(j_common_ptr cinfo, int level) {
  auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
  if (level < 0 && errors->warning[0] == '\0') {
    cinfo->err->format_message(cinfo, errors->warning);
  }
}

struct FileCloser {
  void operator()(FILE* f) const { std::fclose(f); }
};

// The decoded luminance, stored row by row as the rows decode (never sized from the header
// alone: JPEG has no bound on how far a file can expand, so the rows must prove themselves).
struct JpegDecoded {
  int width = 0;
  int height = 0;
  int channels = 0;
  PixelVector pixels;
};

bool DecodeJpeg(const std::filesystem::path& path, FILE* file, JpegDecoded& out,
                JpegErrors& errors) {
  jpeg_decompress_struct cinfo;
  cinfo.err = jpeg_std_error(&errors.manager);
  errors.manager.error_exit = JpegErrorExit;
  errors.manager.emit_message = JpegEmitMessage;
  std::vector<JSAMPLE> row;
  if (setjmp(errors.jump)) {
    jpeg_destroy_decompress(&cinfo);
    return false;
  }
  jpeg_create_decompress(&cinfo);
  jpeg_stdio_src(&cinfo, file);
  jpeg_read_header(&cinfo, TRUE);
  const unsigned long long file_bytes = FileBytes(path);
  try {
    CheckDeclaredSize(path, "JPEG", cinfo.image_width, cinfo.image_height, 0, 0, "");
  } catch (...) {
    jpeg_destroy_decompress(&cinfo);
    throw;
  }
  // libjpeg's own working memory (a progressive file keeps every DCT coefficient, 2 bytes per
  // sample) is capped at 64 MB or 512 bytes per byte of file, whichever is larger: beyond
  // that libjpeg stops with "backing store not supported" instead of allocating.
  cinfo.mem->max_memory_to_use =
      static_cast<long>(std::max<unsigned long long>(64ull << 20, file_bytes * 512ull));
  if (cinfo.jpeg_color_space != JCS_GRAYSCALE) cinfo.out_color_space = JCS_RGB;
  jpeg_start_decompress(&cinfo);
  out.width = static_cast<int>(cinfo.output_width);
  out.height = static_cast<int>(cinfo.output_height);
  out.channels = cinfo.output_components;
  if (out.channels != 1 && out.channels != 3) {
    jpeg_destroy_decompress(&cinfo);
    return true;  // refused by the caller
  }
  const size_t width = static_cast<size_t>(out.width);
  row.resize(width * out.channels);
  // What the file can plausibly hold up front (64 pixels per byte); beyond that the storage
  // grows with the rows that really decode.
  out.pixels.reserve(std::min<size_t>(width * out.height, file_bytes * 64));
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW pointer = row.data();
    if (jpeg_read_scanlines(&cinfo, &pointer, 1) != 1) break;
    // A damaged file (libjpeg warns, then pads with grey): stop at once, nothing more to store.
    if (errors.warning[0] != '\0') break;
    const size_t start = out.pixels.size();
    out.pixels.resize(start + width);
    float* dst = out.pixels.data() + start;
    if (out.channels == 1) {
      for (size_t u = 0; u < width; ++u) dst[u] = row[u];
    } else {
      for (size_t u = 0; u < width; ++u) {
        const JSAMPLE* p = &row[3 * u];
        dst[u] = Luminance(p[0], p[1], p[2]);
      }
    }
  }
  if (errors.warning[0] == '\0' && out.pixels.size() == width * out.height) {
    jpeg_finish_decompress(&cinfo);
  }
  jpeg_destroy_decompress(&cinfo);
  return true;
}

}  // namespace

Image ReadJpegImage(const std::filesystem::path& path) {
  std::unique_ptr<FILE, FileCloser> file(std::fopen(path.c_str(), "rb"));
  SKYREG_REQUIRE(file != nullptr, path.string() << ": cannot open file");
  JpegErrors errors{};
  JpegDecoded decoded;
  if (!DecodeJpeg(path, file.get(), decoded, errors)) {
    if (errors.manager.msg_code == JERR_NO_BACKING_STORE) {
      throw InputError(path.string() + ": JPEG would need more decoder memory than skyreg allows "
                       "(64 MB, or 512 bytes per byte of file, for a progressive or multi-scan "
                       "JPEG; docs/limits.md): the declared size is false or the file is huge");
    }
    throw InputError(path.string() + ": cannot read JPEG (corrupt?): libjpeg: " + errors.error);
  }
  SKYREG_REQUIRE(errors.warning[0] == '\0',
                 path.string() << ": damaged JPEG (truncated or corrupt): libjpeg: "
                               << errors.warning);
  SKYREG_REQUIRE(decoded.channels == 1 || decoded.channels == 3,
                 path.string() << ": JPEG with " << decoded.channels
                               << " components is not supported");
  SKYREG_REQUIRE(decoded.pixels.size() == size_t(decoded.width) * decoded.height,
                 path.string() << ": damaged JPEG: only "
                               << decoded.pixels.size() / std::max(1, decoded.width) << " of "
                               << decoded.height << " rows decode");
  Image image;
  image.width = decoded.width;
  image.height = decoded.height;
  image.pixels = std::move(decoded.pixels);
  return image;
}

}  // namespace skyreg::image_internal
