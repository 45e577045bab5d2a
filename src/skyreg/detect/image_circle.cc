#include "skyreg/detect/image_circle.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "skyreg/util/error.h"

namespace skyreg {

void ImageCircleOptions::Check() const {
  SKYREG_REQUIRE(std::isfinite(min_contrast_sigma) && min_contrast_sigma > 0,
                 "image circle: min_contrast_sigma must be > 0, got " << min_contrast_sigma);
  SKYREG_REQUIRE(min_dark_fraction >= 0 && min_dark_fraction < 1,
                 "image circle: min_dark_fraction must be in [0, 1), got " << min_dark_fraction);
  SKYREG_REQUIRE(min_points >= 3, "image circle: min_points must be >= 3, got " << min_points);
  SKYREG_REQUIRE(min_coverage_deg >= 0 && min_coverage_deg <= 360,
                 "image circle: min_coverage_deg must be in [0, 360], got " << min_coverage_deg);
}

double ImageCircle::RadiusAbout(double u, double v) const {
  return std::max(0.0, radius_px - std::hypot(u - cx_px, v - cy_px));
}

namespace {

constexpr int kRays = 720;
constexpr double kRimFraction = 0.05;  // the rim: this far from the dark level to the sky's

double Median(std::vector<double> values) {
  if (values.empty()) return std::nan("");
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  return values[mid];
}

double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return std::nan("");
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(q * (values.size() - 1) + 0.5));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

// The median of each block of side `b` (NaN when fewer than half its pixels are finite).
struct Blocks {
  int side = 0, nx = 0, ny = 0;
  std::vector<double> value;  // ny * nx
  double At(int i, int j) const { return value[static_cast<size_t>(j) * nx + i]; }
  // The block holding pixel (u, v), or NaN outside the frame.
  double AtPixel(double u, double v) const {
    // Pixels of the partial blocks at the right and bottom edges take the last whole block.
    const int i = std::min(nx - 1, static_cast<int>(std::floor((u + 0.5) / side)));
    const int j = std::min(ny - 1, static_cast<int>(std::floor((v + 0.5) / side)));
    if (i < 0 || j < 0) return std::nan("");
    return At(i, j);
  }
  Eigen::Vector2d Centre(int i, int j) const {
    return {(i + 0.5) * side - 0.5, (j + 0.5) * side - 0.5};
  }
};

// Each block's median is taken over a 4 x 4 (at most) lattice of its pixels: 16 samples are
// plenty for a level that stars cover a few per cent of, and keep the search to a few ms on
// any frame.
Blocks BlockMedians(const Image& image, int side) {
  Blocks b;
  b.side = side;
  b.nx = image.width / side;
  b.ny = image.height / side;
  b.value.assign(static_cast<size_t>(b.nx) * b.ny, std::nan(""));
  const int stride = std::max(1, side / 4);
  const int samples_per_side = (side + stride - 1) / stride;
  std::vector<float> buffer;
  for (int j = 0; j < b.ny; ++j) {
    for (int i = 0; i < b.nx; ++i) {
      buffer.clear();
      for (int v = j * side + stride / 2; v < (j + 1) * side; v += stride) {
        for (int u = i * side + stride / 2; u < (i + 1) * side; u += stride) {
          const float x = image.at(u, v);
          if (std::isfinite(x)) buffer.push_back(x);
        }
      }
      if (2 * buffer.size() < static_cast<size_t>(samples_per_side) * samples_per_side) continue;
      const size_t mid = buffer.size() / 2;
      std::nth_element(buffer.begin(), buffer.begin() + mid, buffer.end());
      b.value[static_cast<size_t>(j) * b.nx + i] = buffer[mid];
    }
  }
  return b;
}

// Mean of the finite pixels of a strip across the ray at distance t (nearest pixels).
double StripMean(const Image& image, const Eigen::Vector2d& c, const Eigen::Vector2d& d, double t) {
  const Eigen::Vector2d n(-d.y(), d.x());
  double sum = 0;
  int count = 0;
  for (int s = -2; s <= 2; ++s) {
    const Eigen::Vector2d p = c + t * d + s * n;
    const int u = static_cast<int>(std::lround(p.x())), v = static_cast<int>(std::lround(p.y()));
    if (u < 0 || v < 0 || u >= image.width || v >= image.height) continue;
    const float x = image.at(u, v);
    if (!std::isfinite(x)) continue;
    sum += x;
    ++count;
  }
  return count > 0 ? sum / count : std::nan("");
}

// Distance from c along unit d to the frame's pixel-centre rectangle.
double DistanceToFrameEdge(const Eigen::Vector2d& c, const Eigen::Vector2d& d, int w, int h) {
  double t = std::numeric_limits<double>::infinity();
  if (d.x() > 1e-12) t = std::min(t, (w - 1 - c.x()) / d.x());
  if (d.x() < -1e-12) t = std::min(t, -c.x() / d.x());
  if (d.y() > 1e-12) t = std::min(t, (h - 1 - c.y()) / d.y());
  if (d.y() < -1e-12) t = std::min(t, -c.y() / d.y());
  return std::max(0.0, t);
}

struct CircleFit {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0;
  bool ok = false;
};

CircleFit FitCircle(const std::vector<Eigen::Vector2d>& points) {
  CircleFit fit;
  if (points.size() < 3) return fit;
  Eigen::MatrixXd a(points.size(), 3);
  Eigen::VectorXd rhs(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    a(i, 0) = points[i].x();
    a(i, 1) = points[i].y();
    a(i, 2) = 1.0;
    rhs(i) = -points[i].squaredNorm();
  }
  const Eigen::Vector3d s = a.colPivHouseholderQr().solve(rhs);
  fit.centre = Eigen::Vector2d(-s(0) / 2, -s(1) / 2);
  const double r2 = fit.centre.squaredNorm() - s(2);
  if (!(r2 > 0) || !s.allFinite()) return fit;
  fit.radius = std::sqrt(r2);
  fit.ok = true;
  return fit;
}

double CoverageDeg(const std::vector<Eigen::Vector2d>& points, const Eigen::Vector2d& centre) {
  if (points.empty()) return 0;
  std::vector<double> angles;
  for (const Eigen::Vector2d& p : points) angles.push_back(std::atan2(p.y() - centre.y(), p.x() - centre.x()));
  std::sort(angles.begin(), angles.end());
  double gap = angles.front() + 2 * M_PI - angles.back();
  for (size_t i = 1; i < angles.size(); ++i) gap = std::max(gap, angles[i] - angles[i - 1]);
  return (2 * M_PI - gap) * 180.0 / M_PI;
}

// The dark and sky levels of a block grid (step 2 of the header's method).
struct Levels {
  double dark_adu = 0, sky_adu = 0, contrast = 0, noise = 0;
  size_t n_blocks = 0, n_central = 0, n_dark = 0;  // n_dark: below half way up
};

Levels MeasureLevels(const Blocks& blocks, const Eigen::Vector2d& frame_centre, int small_side) {
  Levels levels;
  std::vector<double> all, central;
  for (int j = 0; j < blocks.ny; ++j) {
    for (int i = 0; i < blocks.nx; ++i) {
      const double x = blocks.At(i, j);
      if (!std::isfinite(x)) continue;
      all.push_back(x);
      if ((blocks.Centre(i, j) - frame_centre).norm() < 0.25 * small_side) central.push_back(x);
    }
  }
  levels.n_blocks = all.size();
  levels.n_central = central.size();
  if (all.empty() || central.empty()) return levels;
  levels.dark_adu = Quantile(all, 0.05);
  levels.sky_adu = Median(central);
  levels.contrast = levels.sky_adu - levels.dark_adu;
  std::vector<double> darkest;
  const double fifth = Quantile(all, 0.2);
  for (double x : all) {
    if (x <= fifth) darkest.push_back(x);
  }
  const double dark_median = Median(darkest);
  for (double& x : darkest) x = std::abs(x - dark_median);
  levels.noise = std::max({1.4826 * Median(darkest),
                           1e-6 * std::max(std::abs(levels.sky_adu), std::abs(levels.dark_adu)),
                           1e-12});
  const double mid = levels.dark_adu + 0.5 * levels.contrast;
  for (double x : all) levels.n_dark += x < mid;
  return levels;
}

std::string NoSurround(double contrast_sigma) {
  std::ostringstream os;
  os << "no dark surround: the centre's level is " << contrast_sigma << " sigma above the darkest blocks'";
  return os.str();
}

}  // namespace

std::optional<ImageCircle> FindImageCircle(const Image& image, const ImageCircleOptions& options,
                                           std::string* why_not) {
  options.Check();
  auto refuse = [&](const std::string& why) -> std::optional<ImageCircle> {
    if (why_not) *why_not = why;
    return std::nullopt;
  };
  const int small_side = std::min(image.width, image.height);
  if (small_side < 64) return refuse("frame smaller than 64 px");
  const int side = std::max(4, small_side / 200);
  const Eigen::Vector2d frame_centre((image.width - 1) / 2.0, (image.height - 1) / 2.0);

  // 1b. A cheap look first (issue 24: this runs on every detection): the same levels on a
  // coarse grid (32 blocks across, ~1000 blocks of 16 samples each, well under a ms). Each
  // coarse block is a median of 16 samples like a fine one, so the contrast in noise units is
  // estimated alike; a frame below half the threshold there, or with under half the dark
  // fraction, has no circle the fine grid could find. A real fisheye's disc stands hundreds of
  // sigma above its surround.
  {
    const Blocks coarse = BlockMedians(image, std::max(side, small_side / 32));
    const Levels levels = MeasureLevels(coarse, frame_centre, small_side);
    if (levels.n_blocks >= 100 && levels.n_central > 0) {
      if (!(levels.contrast > 0.5 * options.min_contrast_sigma * levels.noise)) {
        return refuse(NoSurround(levels.contrast / levels.noise));
      }
      if (levels.n_dark < 0.5 * options.min_dark_fraction * levels.n_blocks) {
        return refuse("too little dark frame");
      }
    }
  }
  const Blocks blocks = BlockMedians(image, side);

  // 2. Levels.
  const Levels levels = MeasureLevels(blocks, frame_centre, small_side);
  if (levels.n_blocks < 100 || levels.n_central == 0) return refuse("too few measurable blocks");
  ImageCircle circle;
  circle.dark_adu = levels.dark_adu;
  circle.sky_adu = levels.sky_adu;
  const double contrast = levels.contrast;
  const double noise = levels.noise;
  if (!(contrast > options.min_contrast_sigma * noise)) return refuse(NoSurround(contrast / noise));
  const double mid = circle.dark_adu + 0.5 * contrast;
  // The sky of a real lens fades toward its rim (to a third of the centre's level on a
  // circular fisheye's last 5 %): the rim is where the level is nearly the dark one.
  const double low = circle.dark_adu + kRimFraction * contrast;
  size_t n_dark = 0;
  Eigen::Vector2d lit_sum = Eigen::Vector2d::Zero();
  size_t n_lit = 0;
  for (int j = 0; j < blocks.ny; ++j) {
    for (int i = 0; i < blocks.nx; ++i) {
      const double x = blocks.At(i, j);
      if (!std::isfinite(x)) continue;
      if (x < mid) {
        ++n_dark;
      } else {
        lit_sum += blocks.Centre(i, j);
        ++n_lit;
      }
    }
  }
  if (n_dark < options.min_dark_fraction * levels.n_blocks) return refuse("too little dark frame");
  if (n_lit == 0) return refuse("no lit blocks");
  const Eigen::Vector2d start = lit_sum / static_cast<double>(n_lit);

  // 3. Rays: coarse edges from the block grid, refined at full resolution.
  std::vector<Eigen::Vector2d> edges;
  std::vector<char> sharp;  // per edge point: the rim falls steeply there
  for (int k = 0; k < kRays; ++k) {
    const double a = 2 * M_PI * k / kRays;
    const Eigen::Vector2d d(std::cos(a), std::sin(a));
    const double t_frame = DistanceToFrameEdge(start, d, image.width, image.height);
    const double step = 0.5 * side;
    if (t_frame < 4 * side) continue;
    const double outer = blocks.AtPixel((start + t_frame * d).x(), (start + t_frame * d).y());
    if (!(outer < low)) continue;  // lit (or unmeasured) at the frame edge: the circle is cut
    // Walking out from the centre: the first point where the blocks stay dark for a whole
    // block (a dark ring inside a lens's rim ends the sky there, whatever glows beyond it).
    double t_edge = -1;
    for (double t = 0; t + step <= t_frame; t += step) {
      const Eigen::Vector2d p = start + t * d, q = start + (t + step) * d, r = start + (t + 2 * step) * d;
      const bool dark_here = blocks.AtPixel(p.x(), p.y()) < low;
      const bool dark_next = blocks.AtPixel(q.x(), q.y()) < low;
      const bool dark_after = t + 2 * step > t_frame || blocks.AtPixel(r.x(), r.y()) < low;
      if (dark_here && dark_next && dark_after) {
        t_edge = t;
        break;
      }
    }
    if (t_edge < 3 * side) continue;
    ++circle.n_rays;
    // Full resolution: the profile from 3 blocks inside to 2 outside, and its first fall below
    // half way between the sky just inside and the dark level, walking out.
    const double t0 = t_edge - 3 * side, t1 = std::min(t_frame, t_edge + 2 * side);
    std::vector<double> ts, profile;
    for (double t = t0; t <= t1; t += 0.5) {
      ts.push_back(t);
      profile.push_back(StripMean(image, start, d, t));
    }
    std::vector<double> inside;
    for (size_t i = 0; i < ts.size(); ++i) {
      if (std::isfinite(profile[i]) && ts[i] <= t_edge - 2 * side) inside.push_back(profile[i]);
    }
    const double sky_local = Median(inside);
    if (!(sky_local - circle.dark_adu > 0.25 * contrast)) continue;
    const double half = circle.dark_adu + kRimFraction * (sky_local - circle.dark_adu);
    for (size_t i = 1; i < ts.size(); ++i) {
      const double hi = profile[i - 1], lo = profile[i];
      if (!(std::isfinite(hi) && std::isfinite(lo)) || ts[i] < t_edge - side) continue;
      if (hi >= half && lo < half) {
        const double t = ts[i - 1] + 0.5 * (hi - half) / (hi - lo);
        // A rim falls from 60 % to 10 % of the sky just inside within the window (5 blocks,
        // 2.5 % of the frame); a lens's vignetting falls over a good part of the frame.
        const double level = sky_local - circle.dark_adu;
        bool high_before = false, low_after = false;
        for (size_t m = 0; m < ts.size(); ++m) {
          if (!std::isfinite(profile[m])) continue;
          if (m < i && profile[m] >= circle.dark_adu + 0.6 * level) high_before = true;
          if (m >= i && profile[m] <= circle.dark_adu + 0.1 * level) low_after = true;
        }
        edges.push_back(start + t * d);
        sharp.push_back(high_before && low_after);
        break;
      }
    }
  }

  // 4. Robust fit.
  CircleFit fit = FitCircle(edges);
  std::vector<Eigen::Vector2d> kept = edges;
  std::vector<char> kept_sharp = sharp;
  for (int iteration = 0; iteration < 20 && fit.ok; ++iteration) {
    std::vector<double> residuals;
    for (const Eigen::Vector2d& p : kept) residuals.push_back(std::abs((p - fit.centre).norm() - fit.radius));
    const double gate = std::max(1.0, 3 * 1.4826 * Median(residuals));
    std::vector<Eigen::Vector2d> next;
    std::vector<char> next_sharp;
    for (size_t i = 0; i < kept.size(); ++i) {
      if (std::abs((kept[i] - fit.centre).norm() - fit.radius) <= gate) {
        next.push_back(kept[i]);
        next_sharp.push_back(kept_sharp[i]);
      }
    }
    if (next.size() == kept.size()) break;
    kept = std::move(next);
    kept_sharp = std::move(next_sharp);
    fit = FitCircle(kept);
  }
  if (!fit.ok) return refuse("no circle through the frame's edge points");
  double sum2 = 0;
  for (const Eigen::Vector2d& p : kept) sum2 += std::pow((p - fit.centre).norm() - fit.radius, 2);
  circle.cx_px = fit.centre.x();
  circle.cy_px = fit.centre.y();
  circle.radius_px = fit.radius;
  circle.n_points = static_cast<int>(kept.size());
  circle.rms_px = kept.empty() ? 0 : std::sqrt(sum2 / kept.size());
  circle.coverage_deg = CoverageDeg(kept, fit.centre);

  // 5. Checks.
  std::ostringstream os;
  os.precision(4);
  if (circle.n_points < options.min_points) {
    os << "only " << circle.n_points << " edge points fit a circle (" << options.min_points << " needed)";
    return refuse(os.str());
  }
  if (circle.coverage_deg < options.min_coverage_deg) {
    os << "the edge points span only " << circle.coverage_deg << " deg of the circle";
    return refuse(os.str());
  }
  if (circle.rms_px > std::max(1.5, 0.0075 * circle.radius_px)) {
    os << "the edge is not a circle (rms " << circle.rms_px << " px about the best one)";
    return refuse(os.str());
  }
  const long n_sharp = std::count(kept_sharp.begin(), kept_sharp.end(), 1);
  if (2 * n_sharp < static_cast<long>(kept_sharp.size())) {
    os << "the edge is a gradual fall (" << n_sharp << " of " << kept_sharp.size()
       << " points fall steeply): vignetting, not an image circle";
    return refuse(os.str());
  }
  size_t outside_blocks = 0, outside_dark = 0, inside_blocks = 0, inside_lit = 0;
  const double half_diagonal = side / std::sqrt(2.0);
  for (int j = 0; j < blocks.ny; ++j) {
    for (int i = 0; i < blocks.nx; ++i) {
      const double x = blocks.At(i, j);
      if (!std::isfinite(x)) continue;
      const double r = (blocks.Centre(i, j) - fit.centre).norm();
      if (r > circle.radius_px + half_diagonal + 1) {
        ++outside_blocks;
        outside_dark += x < mid;
      } else if (r < circle.radius_px - half_diagonal - 1) {
        ++inside_blocks;
        inside_lit += x >= mid;
      }
    }
  }
  if (outside_blocks == 0 || outside_dark < 0.9 * outside_blocks) {
    os << "the frame outside the circle is not dark (" << outside_dark << " of " << outside_blocks
       << " blocks)";
    return refuse(os.str());
  }
  if (inside_lit < 0.5 * inside_blocks) {
    os << "the disc is not lit (" << inside_lit << " of " << inside_blocks << " blocks)";
    return refuse(os.str());
  }
  if (why_not) why_not->clear();
  return circle;
}

}  // namespace skyreg
