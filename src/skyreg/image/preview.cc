// Asinh preview stretch and the cairo overlay facade (cairo.h, through image/cairo_api.h, stays
// in this file). Cairo is loaded on the first overlay (cairo_api.h says why).
#include "skyreg/image/preview.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "skyreg/image/cairo_api.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"

namespace skyreg {

using image_internal::Cairo;
namespace {

// Up to ~1e6 finite pixel values, evenly subsampled.
std::vector<float> Sample(const Image& image) {
  const size_t step = std::max<size_t>(1, image.pixels.size() / 1000000);
  std::vector<float> values;
  values.reserve(image.pixels.size() / step + 1);
  for (size_t i = 0; i < image.pixels.size(); i += step) {
    if (std::isfinite(image.pixels[i])) values.push_back(image.pixels[i]);
  }
  return values;
}

float Quantile(std::vector<float>& values, double q) {
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(q * (values.size() - 1)));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

}  // namespace

namespace {

// The mean of the finite pixels of each bin x bin block (NaN where none is).
Image BinnedMean(const Image& image, int bin) {
  Image out(image.width / bin, image.height / bin);
  std::vector<double> sum(out.width), count(out.width);
  for (int v = 0; v < out.height; ++v) {
    std::fill(sum.begin(), sum.end(), 0.0);
    std::fill(count.begin(), count.end(), 0.0);
    for (int dv = 0; dv < bin; ++dv) {
      const float* row = &image.pixels[size_t(v * bin + dv) * image.width];
      for (int u = 0; u < out.width; ++u) {
        for (int du = 0; du < bin; ++du) {
          const float x = row[u * bin + du];
          if (std::isfinite(x)) {
            sum[u] += x;
            count[u] += 1;
          }
        }
      }
    }
    for (int u = 0; u < out.width; ++u) {
      out.at(u, v) = count[u] > 0 ? static_cast<float>(sum[u] / count[u]) : std::numeric_limits<float>::quiet_NaN();
    }
  }
  return out;
}

}  // namespace

Raster8 AsinhPreview(const Image& full, const PreviewOptions& options) {
  SKYREG_REQUIRE(options.bin >= 1 && options.bin <= 4096, "preview: bin must be 1..4096, got " << options.bin);
  if (full.empty() || full.width / options.bin < 1 || full.height / options.bin < 1) return {};
  const Image binned = options.bin > 1 ? BinnedMean(full, options.bin) : Image();
  const Image& image = options.bin > 1 ? binned : full;
  Raster8 out(image.width, image.height, 1);
  std::vector<float> values = Sample(image);
  if (values.empty()) return out;
  const float median = Quantile(values, 0.5);
  std::vector<float> deviations(values.size());
  for (size_t i = 0; i < values.size(); ++i) deviations[i] = std::abs(values[i] - median);
  float sigma = 1.4826f * Quantile(deviations, 0.5);
  const float white_raw = Quantile(values, options.white_quantile);
  float maximum = *std::max_element(values.begin(), values.end());
  if (!(sigma > 0)) sigma = std::max(1e-6f, (maximum - median) * 1e-3f);
  const double black = median - options.black_sigma * sigma;
  const double soft = std::max(1e-12, options.soft_sigma * sigma);
  const double white = std::max<double>(white_raw, black + 20.0 * sigma);
  const double norm = 1.0 / std::asinh((white - black) / soft);
  // The grey level of x is round(255 y), y = clamp(asinh((x - black) / soft) * norm, 0, 1):
  // the number of levels k = 1..255 whose threshold x_k = black + soft sinh((k - 0.5) / 255 /
  // norm) x reaches (y is increasing in x). Counting them by a binary search over the 255
  // thresholds costs 8 comparisons a pixel instead of an asinh (it was 14 % of an overlay's
  // time on a 12 Mpx frame); a pixel within rounding of a threshold may land one level off.
  // threshold[255] = +inf pads the table to 256 so that the search is 8 fixed halvings
  // without branches.
  std::array<double, 256> threshold;
  for (int k = 1; k <= 255; ++k) threshold[k - 1] = black + soft * std::sinh((k - 0.5) / 255.0 / norm);
  threshold[255] = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    const double x = image.pixels[i];
    int level = 0;  // the number of thresholds <= x
    for (int step = 128; step >= 1; step /= 2) level += threshold[level + step - 1] <= x ? step : 0;
    out.data[i] = std::isfinite(x) ? static_cast<uint8_t>(level) : 0;
  }
  return out;
}

struct Overlay::Impl {
  cairo_surface_t* surface = nullptr;
  cairo_t* cr = nullptr;
  int width = 0;
  int height = 0;
};

Overlay::Overlay(const Raster8& background, int bin) : impl_(std::make_unique<Impl>()) {
  SKYREG_REQUIRE(bin >= 1 && bin <= 4096, "overlay: bin must be 1..4096, got " << bin);
  SKYREG_REQUIRE(background.width > 0 && background.height > 0 &&
                     (background.channels == 1 || background.channels == 3),
                 "overlay background must be a non-empty grey or RGB raster");
  impl_->width = background.width;
  impl_->height = background.height;
  impl_->surface =
      Cairo().cairo_image_surface_create(CAIRO_FORMAT_RGB24, background.width, background.height);
  SKYREG_CHECK(
      Cairo().cairo_surface_status(impl_->surface) == CAIRO_STATUS_SUCCESS,
      "cairo: " << Cairo().cairo_status_to_string(Cairo().cairo_surface_status(impl_->surface)));
  Cairo().cairo_surface_flush(impl_->surface);
  unsigned char* data = Cairo().cairo_image_surface_get_data(impl_->surface);
  const int stride = Cairo().cairo_image_surface_get_stride(impl_->surface);
  const int c = background.channels;
  for (int v = 0; v < background.height; ++v) {
    auto* row = reinterpret_cast<uint32_t*>(data + size_t(v) * stride);
    for (int u = 0; u < background.width; ++u) {
      const uint8_t* p = &background.data[(size_t(v) * background.width + u) * c];
      const uint32_t r = p[0], g = p[c == 3 ? 1 : 0], b = p[c == 3 ? 2 : 0];
      row[u] = (r << 16) | (g << 8) | b;
    }
  }
  Cairo().cairo_surface_mark_dirty(impl_->surface);
  impl_->cr = Cairo().cairo_create(impl_->surface);
  // Pixel centres at integer coordinates (conventions.md): cairo's pixel (0,0) spans [0, 1];
  // an image pixel u spans [u, u + 1] / bin of the shrunk picture, so u goes to (u + 0.5) / bin.
  if (bin > 1) Cairo().cairo_scale(impl_->cr, 1.0 / bin, 1.0 / bin);
  Cairo().cairo_translate(impl_->cr, 0.5, 0.5);
}

Overlay::~Overlay() {
  if (impl_->cr != nullptr) Cairo().cairo_destroy(impl_->cr);
  if (impl_->surface != nullptr) Cairo().cairo_surface_destroy(impl_->surface);
}

int Overlay::width() const { return impl_->width; }
int Overlay::height() const { return impl_->height; }

void Overlay::Circle(double u, double v, double radius_px, OverlayColor color, double line_px) {
  Cairo().cairo_new_path(impl_->cr);
  Cairo().cairo_set_source_rgb(impl_->cr, color.r, color.g, color.b);
  Cairo().cairo_set_line_width(impl_->cr, line_px);
  Cairo().cairo_arc(impl_->cr, u, v, std::max(0.5, radius_px), 0.0, 2.0 * M_PI);
  Cairo().cairo_stroke(impl_->cr);
}

void Overlay::Cross(double u, double v, double half_size_px, OverlayColor color, double line_px) {
  Line(u - half_size_px, v, u + half_size_px, v, color, line_px);
  Line(u, v - half_size_px, u, v + half_size_px, color, line_px);
}

void Overlay::Line(double u0, double v0, double u1, double v1, OverlayColor color,
                   double line_px) {
  Cairo().cairo_new_path(impl_->cr);
  Cairo().cairo_set_source_rgb(impl_->cr, color.r, color.g, color.b);
  Cairo().cairo_set_line_width(impl_->cr, line_px);
  Cairo().cairo_move_to(impl_->cr, u0, v0);
  Cairo().cairo_line_to(impl_->cr, u1, v1);
  Cairo().cairo_stroke(impl_->cr);
}

void Overlay::Label(double u, double v, const std::string& text, OverlayColor color,
                    double size_px) {
  cairo_t* cr = impl_->cr;
  Cairo().cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_BOLD);
  Cairo().cairo_set_font_size(cr, size_px);
  Cairo().cairo_new_path(cr);
  Cairo().cairo_move_to(cr, u, v);
  Cairo().cairo_text_path(cr, text.c_str());
  Cairo().cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
  Cairo().cairo_set_line_width(cr, std::max(1.5, size_px / 5.0));
  Cairo().cairo_stroke_preserve(cr);
  Cairo().cairo_set_source_rgb(cr, color.r, color.g, color.b);
  Cairo().cairo_fill(cr);
}

void Overlay::WritePng(const std::filesystem::path& path) const {
  // Through libpng at a low compression level (WritePng8) rather than cairo's own writer:
  // on a 12 Mpx frame zlib's default level took most of the 4.9 s the overlay cost, for a
  // file only about a tenth smaller.
  Cairo().cairo_surface_flush(impl_->surface);
  const unsigned char* data = Cairo().cairo_image_surface_get_data(impl_->surface);
  const int stride = Cairo().cairo_image_surface_get_stride(impl_->surface);
  Raster8 rgb;
  rgb.width = impl_->width;
  rgb.height = impl_->height;
  rgb.channels = 3;
  rgb.data.resize(size_t(rgb.width) * rgb.height * 3);
  for (int v = 0; v < rgb.height; ++v) {
    const auto* row = reinterpret_cast<const uint32_t*>(data + size_t(v) * stride);
    uint8_t* out = &rgb.data[size_t(v) * rgb.width * 3];
    for (int u = 0; u < rgb.width; ++u) {
      const uint32_t p = row[u];  // CAIRO_FORMAT_RGB24: 0x00RRGGBB in native order
      out[3 * u] = static_cast<uint8_t>(p >> 16);
      out[3 * u + 1] = static_cast<uint8_t>(p >> 8);
      out[3 * u + 2] = static_cast<uint8_t>(p);
    }
  }
  WritePng8(path, rgb);  // plain path, atomic; throws InputError naming it
}

}  // namespace skyreg
