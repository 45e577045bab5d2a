#include "skyreg/solve/solve_overlay.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <vector>

#include "skyreg/sky/observed.h"
#include "skyreg/solve/sky_maps.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

#include "skyreg/image/preview.h"

namespace skyreg {

namespace {

constexpr OverlayColor kOverlayOrange{1.0, 0.6, 0.1};
constexpr OverlayColor kOverlayGrey{0.75, 0.75, 0.75};
constexpr OverlayColor kOverlayWhite{1.0, 1.0, 1.0};

// The pixel of a direction in the camera frame, or nullopt outside the usable frame.
std::optional<Eigen::Vector2d> PixelOf(const Intrinsics& k, const Eigen::Vector3d& dir_in_cam) {
  if (!CanProject(k.projection, dir_in_cam)) return std::nullopt;
  const Eigen::Vector2d uv = k.ImgFromCam(dir_in_cam);
  if (!uv.allFinite() || !k.IsInImage(uv)) return std::nullopt;
  return uv;
}

// A curve of observed directions (ENU) drawn as segments between consecutive samples inside
// the frame; returns the topmost drawn point (for a label), or nullopt when none is in the frame.
std::optional<Eigen::Vector2d> DrawCurve(Overlay* overlay, const Intrinsics& k, const SkyDirection& sky,
                                         const std::vector<Eigen::Vector3d>& enu, OverlayColor color,
                                         double line) {
  const double max_step_px = 0.1 * std::max(k.width, k.height);
  std::optional<Eigen::Vector2d> previous, top;
  for (const Eigen::Vector3d& d : enu) {
    const std::optional<Eigen::Vector2d> uv = PixelOf(k, sky.RayOfEnu(d));
    if (uv && previous && (*uv - *previous).norm() < max_step_px) {
      overlay->Line(previous->x(), previous->y(), uv->x(), uv->y(), color, line);
    }
    if (uv && (!top || uv->y() < top->y())) top = uv;
    previous = uv;
  }
  return top;
}

// The horizon, the altitude circles and the cardinal points of a horizontal solution.
void DrawHorizontalGrid(Overlay* overlay, const SolveResult& result, double step_deg,
                        double scale) {
  const Intrinsics& k = result.intrinsics;
  const SkyDirection sky = SkyDirectionOf(result);
  constexpr int kSamples = 1440;  // every 0.25 deg of azimuth
  std::vector<double> altitudes = {0.0};
  if (step_deg > 0) {
    for (double a = step_deg; a < 90.0 - 1e-9; a += step_deg) altitudes.push_back(a);
  }
  for (double alt_deg : altitudes) {
    std::vector<Eigen::Vector3d> enu;
    for (int i = 0; i <= kSamples; ++i) {
      enu.push_back(EnuFromAzEl(2.0 * M_PI * i / kSamples, alt_deg * kDegToRad));
    }
    const bool horizon = alt_deg == 0.0;
    const std::optional<Eigen::Vector2d> top =
        DrawCurve(overlay, k, sky, enu, horizon ? kOverlayOrange : kOverlayGrey,
                  (horizon ? 2.0 : 1.0) * scale);
    if (top && !horizon) {
      char text[16];
      std::snprintf(text, sizeof text, "%.0f\u00b0", alt_deg);
      overlay->Label(top->x() + 3 * scale, top->y() - 3 * scale, text, kOverlayGrey, 11.0 * scale);
    }
  }
  const char* names[4] = {"N", "E", "S", "W"};
  for (int i = 0; i < 4; ++i) {
    // Just above the horizon, so the letter sits inside the sky of a circular fisheye.
    const std::optional<Eigen::Vector2d> uv =
        PixelOf(k, sky.RayOfEnu(EnuFromAzEl(i * M_PI / 2, 2.0 * kDegToRad)));
    if (uv) overlay->Label(uv->x() - 5 * scale, uv->y() + 5 * scale, names[i], kOverlayOrange, 16.0 * scale);
  }
}

// Whether pixel `uv` is sky by `mask` (outside the frame: not).
bool OnSky(const SkyMask& mask, const Eigen::Vector2d& uv) {
  const long u = std::lround(uv.x()), v = std::lround(uv.y());
  return u >= 0 && v >= 0 && u < mask.width && v < mask.height &&
         mask.sky[static_cast<size_t>(v) * mask.width + static_cast<size_t>(u)] != 0;
}

// The named catalogue stars brighter than mag_max where the solution puts them, none behind
// `mask` (may be null).
void DrawNamedStars(Overlay* overlay, const SolveResult& result, const Catalog& catalog,
                    double mag_max, double scale, const SkyMask* mask) {
  const Intrinsics& k = result.intrinsics;
  const SkyDirection sky = SkyDirectionOf(result);
  for (uint32_t i = 0; i < catalog.size() && catalog.mag(i) <= mag_max; ++i) {
    const Star star = catalog[i];
    if (star.name.empty()) continue;
    const std::optional<Eigen::Vector3d> ray = sky.RayOfStar(star);  // none below the horizon
    if (!ray) continue;
    const std::optional<Eigen::Vector2d> uv = PixelOf(k, *ray);
    if (!uv) continue;
    if (mask != nullptr && !OnSky(*mask, *uv)) continue;
    overlay->Cross(uv->x(), uv->y(), 6 * scale, kOverlayWhite, 1.2 * scale);
    overlay->Label(uv->x() + 7 * scale, uv->y() + 14 * scale, star.name, kOverlayWhite, 12.0 * scale);
  }
}

}  // namespace

void SolveOverlayOptions::Check() const {
  SKYREG_REQUIRE(max_side_px == 0 || (max_side_px >= 16 && max_side_px <= 1000000),
                 "overlay: max_side_px must be 0 (full size) or 16..1000000, got " << max_side_px);
}

void WriteSolveOverlay(const std::filesystem::path& path,
                       const Image& image,
                       const SolveResult& result,
                       const Catalog* catalog,
                       const SolveOverlayOptions& options) {
  options.Check();
  const int longer = std::max(image.width, image.height);
  PreviewOptions preview;
  if (options.max_side_px > 0 && longer > options.max_side_px) {
    preview.bin = (longer + options.max_side_px - 1) / options.max_side_px;
  }
  Raster8 background = AsinhPreview(image, preview);
  const SkyMask* mask = options.sky_mask;
  if (mask != nullptr && (mask->width != image.width || mask->height != image.height)) mask = nullptr;
  if (mask != nullptr && background.channels == 1) {
    // The masked part at half brightness: a preview pixel is the mean of bin x bin image pixels,
    // judged by the one at its block's centre.
    for (int y = 0; y < background.height; ++y) {
      for (int x = 0; x < background.width; ++x) {
        const Eigen::Vector2d centre((x + 0.5) * preview.bin - 0.5, (y + 0.5) * preview.bin - 0.5);
        if (!OnSky(*mask, centre)) {
          uint8_t& p = background.data[static_cast<size_t>(y) * background.width + x];
          p = static_cast<uint8_t>(p / 2);
        }
      }
    }
  }
  Overlay overlay(background, preview.bin);
  // Sizes scale with the image so the marks stay visible on large frames viewed shrunk.
  const double scale = std::max(1.0, std::max(image.width, image.height) / 1200.0);
  const double radius = 8.0 * scale;
  const double line = 1.5 * scale;
  if (result.solved && result.has_horizontal && result.hints.site && result.hints.time) {
    DrawHorizontalGrid(&overlay, result, options.altitude_step_deg, scale);
  }
  std::vector<char> identified(result.detection.stars.size(), 0);
  for (const SolvedStar& s : result.stars) {
    if (s.detection_index >= 0) identified[s.detection_index] = 1;
  }
  for (size_t i = 0; i < result.detection.stars.size(); ++i) {
    if (identified[i]) continue;
    const DetectedStar& d = result.detection.stars[i];
    overlay.Circle(d.u_px, d.v_px, 0.6 * radius, kOverlayYellow, line);
  }
  const IdentifyQuad& quad = result.identification.quad;
  if (result.identification.identified && quad.observed[0] >= 0) {
    // The quad's vertices are indices into the observed list handed to identification, which
    // is the detection list minus excluded detections; map them back through the matches.
    std::vector<Eigen::Vector2d> vertices;
    for (int k = 0; k < 4; ++k) {
      for (const IdentifyMatch& m : result.identification.matches) {
        if (m.observed_index == quad.observed[k]) {
          vertices.push_back(m.predicted_uv_px);
          break;
        }
      }
    }
    if (vertices.size() == 4) {
      overlay.Line(vertices[0].x(), vertices[0].y(), vertices[1].x(), vertices[1].y(), kOverlayCyan, line);
      overlay.Line(vertices[2].x(), vertices[2].y(), vertices[3].x(), vertices[3].y(), kOverlayCyan, line);
    }
  }
  // Labels: the brightest identified stars (a wide field has thousands), every outlier; a star
  // the named-star pass below names is not labelled twice.
  std::vector<double> label_mags;
  for (const SolvedStar& s : result.stars) {
    if (!s.outlier && s.mag <= options.label_mag_max) label_mags.push_back(s.mag);
  }
  double label_mag_cut = options.label_mag_max;
  if (options.label_count_max >= 0 && label_mags.size() > static_cast<size_t>(options.label_count_max)) {
    std::nth_element(label_mags.begin(), label_mags.begin() + options.label_count_max, label_mags.end());
    label_mag_cut = label_mags[options.label_count_max];
  }
  const bool naming = result.solved && catalog != nullptr && !catalog->empty();
  for (const SolvedStar& s : result.stars) {
    const OverlayColor color = s.outlier ? kOverlayRed : kOverlayGreen;
    overlay.Circle(s.measured_uv_px.x(), s.measured_uv_px.y(), radius, color, line);
    const Eigen::Vector2d tip =
        s.measured_uv_px + options.residual_magnification * (s.measured_uv_px - s.predicted_uv_px);
    overlay.Line(s.measured_uv_px.x(), s.measured_uv_px.y(), tip.x(), tip.y(), kOverlayMagenta, line);
    const bool named_below = naming && !s.name.empty() && s.mag <= options.named_star_mag_max;
    if (s.outlier || (s.mag < label_mag_cut && !named_below)) {
      std::string label = s.name.empty() ? s.id : s.name;
      if (s.outlier) label += " (outlier)";
      overlay.Label(s.measured_uv_px.x() + 1.2 * radius, s.measured_uv_px.y() - 1.2 * radius, label,
                    color, 12.0 * scale);
    }
  }
  if (naming) {
    DrawNamedStars(&overlay, result, *catalog, options.named_star_mag_max, scale, mask);
  }
  char caption[256];
  std::snprintf(caption, sizeof caption, "%s   residuals x%.0f",
                result.summary.BriefReport().c_str(), options.residual_magnification);
  overlay.Label(10 * scale, 20 * scale, caption, kOverlayCyan, 14.0 * scale);
  overlay.WritePng(path);
}

}  // namespace skyreg
