// The libjpeg facade: JPEG reading. jpeglib.h stays in this file.
#include <csetjmp>
#include <cstdio>
#include <memory>
#include <vector>
// jpeglib.h needs FILE and size_t declared first.
#include <jpeglib.h>

#include "skyreg/image/readers.h"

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

struct JpegDecoded {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<JSAMPLE> data;
};

bool DecodeJpeg(FILE* file, JpegDecoded& out, JpegErrors& errors) {
  jpeg_decompress_struct cinfo;
  cinfo.err = jpeg_std_error(&errors.manager);
  errors.manager.error_exit = JpegErrorExit;
  errors.manager.emit_message = JpegEmitMessage;
  if (setjmp(errors.jump)) {
    jpeg_destroy_decompress(&cinfo);
    return false;
  }
  jpeg_create_decompress(&cinfo);
  jpeg_stdio_src(&cinfo, file);
  jpeg_read_header(&cinfo, TRUE);
  if (cinfo.jpeg_color_space != JCS_GRAYSCALE) cinfo.out_color_space = JCS_RGB;
  jpeg_start_decompress(&cinfo);
  out.width = static_cast<int>(cinfo.output_width);
  out.height = static_cast<int>(cinfo.output_height);
  out.channels = cinfo.output_components;
  const size_t stride = size_t(out.width) * out.channels;
  out.data.resize(stride * out.height);
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW row = out.data.data() + stride * cinfo.output_scanline;
    jpeg_read_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_decompress(&cinfo);
  jpeg_destroy_decompress(&cinfo);
  return true;
}

}  // namespace

Image ReadJpegImage(const std::filesystem::path& path) {
  std::unique_ptr<FILE, FileCloser> file(std::fopen(path.c_str(), "rb"));
  SKYREG_REQUIRE(file != nullptr, path.string() << ": cannot open file");
  JpegErrors errors{};
  JpegDecoded decoded;
  if (!DecodeJpeg(file.get(), decoded, errors)) {
    throw InputError(path.string() + ": cannot read JPEG (corrupt?): libjpeg: " + errors.error);
  }
  SKYREG_REQUIRE(errors.warning[0] == '\0',
                 path.string() << ": damaged JPEG (truncated or corrupt): libjpeg: "
                               << errors.warning);
  SKYREG_REQUIRE(decoded.channels == 1 || decoded.channels == 3,
                 path.string() << ": JPEG with " << decoded.channels
                               << " components is not supported");
  Image image(decoded.width, decoded.height);
  if (decoded.channels == 1) {
    for (size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] = decoded.data[i];
  } else {
    for (size_t i = 0; i < image.pixels.size(); ++i) {
      const JSAMPLE* p = &decoded.data[3 * i];
      image.pixels[i] = kLumaR * p[0] + kLumaG * p[1] + kLumaB * p[2];
    }
  }
  return image;
}

}  // namespace skyreg::image_internal
