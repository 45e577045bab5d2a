#include "eval/bench/score.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "skyreg/util/error.h"
#include "skyreg/util/median.h"
#include "skyreg/util/units.h"

namespace skyreg::bench {

const char* VerdictName(Verdict v) {
  switch (v) {
    case Verdict::kSolved: return "solved";
    case Verdict::kNotSolved: return "not";
    case Verdict::kFalse: return "FALSE";
  }
  return "?";
}

void VerdictOptions::Check() const {
  SKYREG_REQUIRE(max_centre_offset_fraction > 0 && max_centre_offset_fraction < 1,
                 "verdict: max_centre_offset_fraction " << max_centre_offset_fraction
                                                        << " outside (0, 1)");
}

// ERFA is only included in sky/'s .cc files (its facade has no separation), so: the angle
// between the unit vectors as atan2(|a x b|, a . b), well conditioned at 0 and at 180 degrees.
double SeparationDeg(const RaDec& a, const RaDec& b) {
  auto unit = [](const RaDec& p) {
    return Eigen::Vector3d(std::cos(p.dec_rad) * std::cos(p.ra_rad),
                           std::cos(p.dec_rad) * std::sin(p.ra_rad), std::sin(p.dec_rad));
  };
  const Eigen::Vector3d u = unit(a), v = unit(b);
  return std::atan2(u.cross(v).norm(), u.dot(v)) * kRadToDeg;
}

BlindScore ScoreBlind(const std::optional<RaDec>& solved_centre, const RaDec& truth_centre,
                      double field_deg, const VerdictOptions& options) {
  options.Check();
  SKYREG_REQUIRE(field_deg > 0 && std::isfinite(field_deg), "verdict: field " << field_deg << " deg must be > 0");
  BlindScore score;
  if (!solved_centre) return score;
  score.centre_offset_deg = SeparationDeg(*solved_centre, truth_centre);
  // A NaN centre (a WCS that does not map its own centre) is a false solution.
  score.verdict = std::isfinite(score.centre_offset_deg) &&
                          score.centre_offset_deg <= options.max_centre_offset_fraction * field_deg
                      ? Verdict::kSolved
                      : Verdict::kFalse;
  return score;
}

double Median(const std::vector<double>& v) { return skyreg::Median(v, 0.0); }

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  q = std::clamp(q, 0.0, 1.0);
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

std::vector<int> MatchNearest(const std::vector<Eigen::Vector2d>& truth,
                              const std::vector<Eigen::Vector2d>& found, int width, int height,
                              double radius) {
  const int cell = 8;
  const int nx = width / cell + 1, ny = height / cell + 1;
  std::vector<std::vector<int>> grid(size_t(nx) * ny);
  for (size_t i = 0; i < found.size(); ++i) {
    const int cx = std::clamp(static_cast<int>(found[i].x() / cell), 0, nx - 1);
    const int cy = std::clamp(static_cast<int>(found[i].y() / cell), 0, ny - 1);
    grid[size_t(cy) * nx + cx].push_back(static_cast<int>(i));
  }
  std::vector<int> match(truth.size(), -1);
  for (size_t t = 0; t < truth.size(); ++t) {
    const int cx = static_cast<int>(truth[t].x() / cell), cy = static_cast<int>(truth[t].y() / cell);
    double best = radius * radius;
    for (int y = std::max(0, cy - 1); y <= std::min(ny - 1, cy + 1); ++y)
      for (int x = std::max(0, cx - 1); x <= std::min(nx - 1, cx + 1); ++x)
        for (int i : grid[size_t(y) * nx + x]) {
          const double d2 = std::pow(found[i].x() - truth[t].x(), 2) + std::pow(found[i].y() - truth[t].y(), 2);
          if (d2 < best) {
            best = d2;
            match[t] = i;
          }
        }
  }
  return match;
}

}  // namespace skyreg::bench
