#include "skyreg/solve/solve_overlay.h"

#include <algorithm>
#include <cstdio>
#include <vector>

#include "skyreg/image/preview.h"

namespace skyreg {

void WriteSolveOverlay(const std::filesystem::path& path,
                       const Image& image,
                       const SolveResult& result,
                       const SolveOverlayOptions& options) {
  Overlay overlay(AsinhPreview(image));
  // Sizes scale with the image so the marks stay visible on large frames viewed shrunk.
  const double scale = std::max(1.0, std::max(image.width, image.height) / 1200.0);
  const double radius = 8.0 * scale;
  const double line = 1.5 * scale;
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
  for (const SolvedStar& s : result.stars) {
    const OverlayColor color = s.outlier ? kOverlayRed : kOverlayGreen;
    overlay.Circle(s.measured_uv_px.x(), s.measured_uv_px.y(), radius, color, line);
    const Eigen::Vector2d tip =
        s.measured_uv_px + options.residual_magnification * (s.measured_uv_px - s.predicted_uv_px);
    overlay.Line(s.measured_uv_px.x(), s.measured_uv_px.y(), tip.x(), tip.y(), kOverlayMagenta, line);
    if (s.mag <= options.label_mag_max || s.outlier) {
      std::string label = s.name.empty() ? s.id : s.name;
      if (s.outlier) label += " (outlier)";
      overlay.Label(s.measured_uv_px.x() + 1.2 * radius, s.measured_uv_px.y() - 1.2 * radius, label,
                    color, 12.0 * scale);
    }
  }
  char caption[256];
  std::snprintf(caption, sizeof caption, "%s   residuals x%.0f",
                result.summary.BriefReport().c_str(), options.residual_magnification);
  overlay.Label(10 * scale, 20 * scale, caption, kOverlayCyan, 14.0 * scale);
  overlay.WritePng(path);
}

}  // namespace skyreg
