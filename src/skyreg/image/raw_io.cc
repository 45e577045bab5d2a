// The LibRaw facade: camera raw reading from the undemosaiced sensor data. libraw.h stays here.
#include <libraw/libraw.h>

#include <algorithm>
#include <memory>

#include "skyreg/image/readers.h"
#include "skyreg/util/luminance.h"

namespace skyreg::image_internal {

Image ReadRawImage(const std::filesystem::path& path, RawMode mode) {
  auto processor = std::make_unique<LibRaw>();  // large object: keep it off the stack
  int status = processor->open_file(path.c_str());
  SKYREG_REQUIRE(status == LIBRAW_SUCCESS,
                 path.string() << ": not a readable image or camera raw file: LibRaw: "
                               << libraw_strerror(status));
  {
    // The declared sensor size against the file before LibRaw allocates the raw buffer: the
    // sensor data are at least one bit per photosite even losslessly compressed (Huffman codes
    // are >= 1 bit), so a file cannot hold more than 8 photosites per byte (docs/limits.md).
    const libraw_image_sizes_t& declared = processor->imgdata.sizes;
    CheckDeclaredSize(path, "camera raw", declared.raw_width, declared.raw_height,
                      double(declared.raw_width) * declared.raw_height / 8.0, 1.0,
                      "at least 1 bit per photosite");
  }
  status = processor->unpack();
  SKYREG_REQUIRE(status == LIBRAW_SUCCESS, path.string() << ": cannot unpack camera raw data "
                                                         << "(truncated or corrupt?): LibRaw: "
                                                         << libraw_strerror(status));
  const libraw_rawdata_t& raw = processor->imgdata.rawdata;
  const libraw_image_sizes_t& sizes = raw.sizes;
  const int width = sizes.width;
  const int height = sizes.height;
  SKYREG_REQUIRE(width >= 2 && height >= 2,
                 path.string() << ": camera raw image is empty (" << width << " x " << height
                               << ")");
  const unsigned black = raw.color.black;
  auto black_of = [&](int c) -> float {
    return static_cast<float>(black + (c >= 0 && c < 4 ? raw.color.cblack[c] : 0));
  };
  if (raw.raw_image != nullptr) {
    const int pitch = sizes.raw_pitch / 2;  // in pixels
    auto value = [&](int row, int col, int& color) -> float {
      color = processor->COLOR(row, col);
      const unsigned short v =
          raw.raw_image[size_t(row + sizes.top_margin) * pitch + col + sizes.left_margin];
      return std::max(0.0f, static_cast<float>(v) - black_of(color));
    };
    const char* cdesc = processor->imgdata.idata.cdesc;
    Image image(width / 2, height / 2);
    for (int v = 0; v < image.height; ++v) {
      for (int u = 0; u < image.width; ++u) {
        float sum = 0.0f, green = 0.0f;
        int greens = 0;
        for (int dy = 0; dy < 2; ++dy) {
          for (int dx = 0; dx < 2; ++dx) {
            int color = 0;
            float x = value(2 * v + dy, 2 * u + dx, color);
            sum += x;
            if (cdesc[color] == 'G') {
              green += x;
              ++greens;
            }
          }
        }
        image.at(u, v) = mode == RawMode::kSuperPixel || greens == 0 ? sum : green / greens;
      }
    }
    return image;
  }
  // Non-Bayer sensors (linear DNG, Foveon): three or four colour planes per pixel.
  const unsigned short(*pixels)[4] = raw.color4_image;
  SKYREG_REQUIRE(pixels != nullptr || raw.color3_image != nullptr,
                 path.string() << ": camera raw file holds no sensor data LibRaw can read");
  Image image(width, height);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const size_t i = size_t(v + sizes.top_margin) * sizes.raw_width + u + sizes.left_margin;
      const unsigned short* p = pixels != nullptr ? pixels[i] : raw.color3_image[i];
      image.at(u, v) = Luminance(std::max(0.0f, p[0] - black_of(0)),
                                 std::max(0.0f, p[1] - black_of(1)),
                                 std::max(0.0f, p[2] - black_of(2)));
    }
  }
  return image;
}

}  // namespace skyreg::image_internal
