#include "skyreg/detect/detect_overlay.h"

#include <algorithm>
#include <string>

#include "skyreg/image/preview.h"
#include "skyreg/util/error.h"

namespace skyreg {

void DetectionOverlayOptions::Check() const {
  SKYREG_REQUIRE(numbered_stars >= 0,
                 "overlay: numbered_stars must be >= 0, got " << numbered_stars);
}

void WriteDetectionOverlay(const std::filesystem::path& path, const Image& image,
                           const DetectionResult& all, const DetectionOverlayOptions& options) {
  options.Check();
  Overlay overlay(AsinhPreview(image));
  const double scale = std::max(1.0, std::max(image.width, image.height) / 1000.0);
  int rank = 0;
  for (const DetectedStar& star : all.stars) {
    const bool rejected = star.Rejected();
    if (rejected) {
      overlay.Cross(star.u_px, star.v_px, 4.0 * scale, kOverlayRed, scale);
      continue;
    }
    OverlayColor color = kOverlayGreen;
    if (star.Has(kDetectEdge)) color = kOverlayMagenta;
    if (star.Has(kDetectBlended)) color = kOverlayCyan;
    if (star.Has(kDetectSaturated)) color = kOverlayYellow;
    const double radius = std::max(5.0 * scale, 1.5 * star.fwhm_px + 2.0);
    overlay.Circle(star.u_px, star.v_px, radius, color, 1.2 * scale);
    if (++rank <= options.numbered_stars) {
      overlay.Label(star.u_px + radius + 1, star.v_px - radius, std::to_string(rank), color,
                    10.0 * scale);
    }
  }
  overlay.WritePng(path);
}

}  // namespace skyreg
