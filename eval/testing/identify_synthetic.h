// eval/testing/identify_synthetic.h: synthetic ground truth for identify_test.cc and
// identify_benchmark.cc (NOT part of the library; header-only, test code).
//
// Independent of the code under test: its own sky (uniform on a spherical cap, power-law
// magnitudes), its own camera frames and pinhole projection written from CONVENTIONS.md.
// A TRUE camera (rotation, focal length, parity) produces the observed centroids (plus noise,
// missing stars, spurious detections); a NOMINAL camera (pointing and roll off, nominal focal
// length) produces the reference map, its field widened by a margin.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "skyreg/identify/identify.h"

namespace skyreg::identify_synthetic {

struct Sky {
  std::vector<Eigen::Vector3d> dir;  // unit directions, "world" frame
  std::vector<double> mag;
};

// n stars uniform on the cap of radius `radius_rad` around +x, magnitudes with cumulative
// counts N(< m) ~ 10^(0.45 m) up to mag_limit (roughly the slope of galactic star counts).
inline Sky MakeSky(int n, double radius_rad, double mag_limit, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Sky sky;
  const double cos_r = std::cos(radius_rad);
  for (int i = 0; i < n; ++i) {
    const double z = cos_r + (1 - cos_r) * uni(rng);  // uniform in area on the cap
    const double phi = 2 * kPi * uni(rng);
    const double s = std::sqrt(std::max(0.0, 1 - z * z));
    sky.dir.emplace_back(z, s * std::cos(phi), s * std::sin(phi));
    sky.mag.push_back(mag_limit + std::log10(1.0 - uni(rng)) / 0.45);
  }
  return sky;
}

// ~250 stars brighter than mag 10 in the paper's 4.3 x 3.5 deg field (16.7 per deg^2) on a
// cap of 10 deg radius (5240 stars), so that even a reference map 2 deg wider is covered.
inline Sky PaperSky(uint64_t seed) {
  std::mt19937_64 rng(seed);
  return MakeSky(5240, 10 * kDegToRad, 10.0, rng);
}

// cam_from_world for boresight `z` and roll `roll_rad`: x0 perpendicular to z and world +z,
// y0 = z x x0, then the roll turns x, y about z as in CONVENTIONS.md.
inline Eigen::Matrix3d CamFromWorld(const Eigen::Vector3d& boresight, double roll_rad) {
  const Eigen::Vector3d z = boresight.normalized();
  const Eigen::Vector3d x0 = Eigen::Vector3d::UnitZ().cross(z).normalized();
  const Eigen::Vector3d y0 = z.cross(x0);
  const Eigen::Vector3d x = std::cos(roll_rad) * x0 + std::sin(roll_rad) * y0;
  const Eigen::Vector3d y = -std::sin(roll_rad) * x0 + std::cos(roll_rad) * y0;
  Eigen::Matrix3d m;
  m.row(0) = x.transpose();
  m.row(1) = y.transpose();
  m.row(2) = z.transpose();
  return m;
}

// A direction `angle_rad` away from `d` toward a random azimuth.
inline Eigen::Vector3d Offset(const Eigen::Vector3d& d, double angle_rad, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uni(0.0, 2 * kPi);
  Eigen::Vector3d perp = d.unitOrthogonal();
  perp = Eigen::AngleAxisd(uni(rng), d) * perp;
  return (std::cos(angle_rad) * d + std::sin(angle_rad) * perp).normalized();
}

struct FrameSpec {
  // The paper's camera: 4608 x 3702 px of 6.5 um, f 400 mm -> 61538.5 px.
  double fx_nominal_px = 400.0 / 6.5 * 1000.0;
  int width = 4608, height = 3702;
  double focal_error = 0;                // f_true = f_nominal * (1 + focal_error)
  double pointing_error_rad = 0;         // nominal boresight this far from the true one
  double roll_rad = 0;                   // true roll
  double roll_error_rad = 0;             // nominal roll = true roll + this
  int parity = 1;                        // -1: the true camera is mirrored (fx < 0)
  double centroid_sigma_px = 0.3;        // per-axis centroid noise
  double missing_fraction = 0.03;        // detections lost at random
  int n_spurious = 5;                    // hot pixels, satellites, ... anywhere, any flux
  double detection_mag_limit = 9.8;      // observed stars brighter than this
  double catalog_mag_limit = 10.0;       // reference stars brighter than this
  double widen_rad = 0.1 * kPi / 180.0;  // reference field margin beyond the image
  double flux_noise_mag = 0.2;           // scatter of measured flux vs catalogue magnitude
};

struct Frame {
  std::vector<ObservedStar> observed;
  std::vector<ReferenceStar> reference;
  NominalCamera camera;
  std::vector<int> truth_sky_index;   // per observed star: sky index, -1 = spurious
  std::vector<int> sky_to_reference;  // per sky star: reference index, -1 = not in the map
  Eigen::Matrix3d ref_cam_from_obs_cam = Eigen::Matrix3d::Identity();
  double scale = 1;
  int parity = 1;
};

// The true boresight is drawn within `boresight_spread_rad` of the sky centre (+x).
inline Frame MakeFrame(const Sky& sky,
                       const FrameSpec& spec,
                       double boresight_spread_rad,
                       std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  Frame f;
  f.camera.fx_px = f.camera.fy_px = spec.fx_nominal_px;
  f.camera.width_px = spec.width;
  f.camera.height_px = spec.height;
  f.camera.cx_px = (spec.width - 1) / 2.0;
  f.camera.cy_px = (spec.height - 1) / 2.0;
  const Eigen::Vector3d true_axis =
      Offset(Eigen::Vector3d::UnitX(), boresight_spread_rad * std::sqrt(uni(rng)), rng);
  const Eigen::Matrix3d true_from_world = CamFromWorld(true_axis, spec.roll_rad);
  const Eigen::Vector3d nominal_axis = Offset(true_axis, spec.pointing_error_rad, rng);
  const Eigen::Matrix3d nominal_from_world =
      CamFromWorld(nominal_axis, spec.roll_rad + spec.roll_error_rad);
  const double f_true = spec.fx_nominal_px * (1 + spec.focal_error);
  f.scale = 1 + spec.focal_error;
  f.parity = spec.parity;
  f.ref_cam_from_obs_cam = nominal_from_world * true_from_world.transpose();

  const double margin_px = std::tan(spec.widen_rad) * spec.fx_nominal_px;
  f.sky_to_reference.assign(sky.dir.size(), -1);
  for (size_t i = 0; i < sky.dir.size(); ++i) {
    if (sky.mag[i] > spec.catalog_mag_limit) continue;
    const Eigen::Vector3d c = nominal_from_world * sky.dir[i];
    if (c.z() <= 0) continue;
    const Eigen::Vector2d uv(spec.fx_nominal_px * c.x() / c.z() + f.camera.cx_px,
                             spec.fx_nominal_px * c.y() / c.z() + f.camera.cy_px);
    if (uv.x() < -margin_px || uv.x() > spec.width - 1 + margin_px || uv.y() < -margin_px ||
        uv.y() > spec.height - 1 + margin_px) {
      continue;
    }
    ReferenceStar r;
    r.uv_px = uv;
    r.dir_in_cam = c.normalized();
    r.catalog_index = static_cast<int>(i);
    r.mag = sky.mag[i];
    f.sky_to_reference[i] = static_cast<int>(f.reference.size());
    f.reference.push_back(r);
  }
  for (size_t i = 0; i < sky.dir.size(); ++i) {
    if (sky.mag[i] > spec.detection_mag_limit || uni(rng) < spec.missing_fraction) continue;
    const Eigen::Vector3d c = true_from_world * sky.dir[i];
    if (c.z() <= 0) continue;
    const Eigen::Vector2d uv(
        spec.parity * f_true * c.x() / c.z() + f.camera.cx_px + spec.centroid_sigma_px * gauss(rng),
        f_true * c.y() / c.z() + f.camera.cy_px + spec.centroid_sigma_px * gauss(rng));
    if (uv.x() < -0.5 || uv.x() > spec.width - 0.5 || uv.y() < -0.5 || uv.y() > spec.height - 0.5) {
      continue;
    }
    ObservedStar o;
    o.uv_px = uv;
    o.flux = std::pow(10.0, -0.4 * (sky.mag[i] + spec.flux_noise_mag * gauss(rng)));
    f.observed.push_back(o);
    f.truth_sky_index.push_back(static_cast<int>(i));
  }
  // Spurious detections: uniform over the image, flux anywhere from the brightest to the
  // faintest star.
  for (int k = 0; k < spec.n_spurious; ++k) {
    ObservedStar o;
    o.uv_px = Eigen::Vector2d(uni(rng) * spec.width - 0.5, uni(rng) * spec.height - 0.5);
    o.flux = std::pow(10.0, -0.4 * (4.0 + (spec.detection_mag_limit - 4.0) * uni(rng)));
    f.observed.push_back(o);
    f.truth_sky_index.push_back(-1);
  }
  // Shuffle so that nothing depends on the generation order.
  std::vector<size_t> perm(f.observed.size());
  for (size_t i = 0; i < perm.size(); ++i) perm[i] = i;
  std::shuffle(perm.begin(), perm.end(), rng);
  std::vector<ObservedStar> obs;
  std::vector<int> truth;
  for (size_t i : perm) {
    obs.push_back(f.observed[i]);
    truth.push_back(f.truth_sky_index[i]);
  }
  f.observed = std::move(obs);
  f.truth_sky_index = std::move(truth);
  return f;
}

// The same reference map, but observed stars at uniformly random (non-sky) positions.
inline void ReplaceObservedByRandom(Frame* f, int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  f->observed.clear();
  f->truth_sky_index.assign(n, -1);
  for (int k = 0; k < n; ++k) {
    ObservedStar o;
    o.uv_px = Eigen::Vector2d(uni(rng) * f->camera.width_px - 0.5, uni(rng) * f->camera.height_px - 0.5);
    o.flux = uni(rng);
    f->observed.push_back(o);
  }
}

// Per observed star: the index of its true reference star, -1 when spurious or not in the map.
inline std::vector<int> TrueReferenceOfObserved(const Frame& f) {
  std::vector<int> out;
  for (int t : f.truth_sky_index) out.push_back(t >= 0 ? f.sky_to_reference[t] : -1);
  return out;
}

// Scores an identification against the truth.
struct Score {
  int with_counterpart = 0;  // observed stars whose star is in the reference map
  int correct = 0;           // matches to the right reference star
  int wrong = 0;             // matches to a wrong star, or of a spurious detection
};

inline Score ScoreMatches(const Frame& f, const IdentifyResult& r) {
  Score s;
  for (int t : f.truth_sky_index) s.with_counterpart += (t >= 0 && f.sky_to_reference[t] >= 0);
  for (const IdentifyMatch& m : r.matches) {
    const int truth = f.truth_sky_index[m.observed_index];
    if (truth >= 0 && f.reference[m.reference_index].catalog_index == truth) {
      ++s.correct;
    } else {
      ++s.wrong;
    }
  }
  return s;
}

}  // namespace skyreg::identify_synthetic
