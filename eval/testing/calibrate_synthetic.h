// eval/testing/calibrate_synthetic.h: synthetic calibration problems with known truth, for
// the tests and the benchmark (no image rendering, no catalogue).
//
// A true camera (intrinsics + cam_from_enu) is chosen; star pixels are drawn uniformly over the
// image, their directions found with the TRUE model (Intrinsics::CamFromImg, then
// cam_from_enu^-1), and the observed centroids are the true projections (Intrinsics::ImgFromCam)
// plus Gaussian noise of known sigma. The initial guess is the nominal camera (data-sheet focal,
// centred principal point, no distortion) and a perturbed attitude, as identification hands
// them over. Seeded: the same seed gives the same problem.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "skyreg/calibrate/calibrate.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/util/units.h"

namespace skyreg::calibrate_synthetic {

struct SyntheticTruth {
  Intrinsics intrinsics;
  Eigen::Quaterniond cam_from_enu = Eigen::Quaterniond::Identity();
  std::vector<Eigen::Vector2d> noise_px;  // injected centroid error of each star
};

struct SyntheticSpec {
  Intrinsics truth;                  // the true intrinsics
  MountPointing pointing;            // the true attitude
  Intrinsics initial;                // the initial guess handed to Calibrate
  double attitude_error_rad = 1e-4;  // initial attitude: random rotation of about this size
  int n_stars = 150;
  double sigma_px = 0.1;   // injected centroid noise per axis
  bool give_sigma = true;  // put sigma_px into the stars (else 0 = unknown)
  double margin_px = 2;    // stars at least this far inside the image
};

// The paper's set-up (PAPER.md section 4): 4608 x 3702 px of 6.5 um, true f 393.02 mm, the
// 400 mm data-sheet value as the start, mount (146.3578, 43.5525, -24.3) deg. The true
// principal point is off-centre by (11.3, -7.6) px and k1 = 0.3 (~2 px at the corners).
inline SyntheticSpec PaperSpec() {
  SyntheticSpec spec;
  spec.truth = Intrinsics::FromNominal(393.02, 6.5, 4608, 3702);
  spec.truth.cx += 11.3;
  spec.truth.cy -= 7.6;
  spec.truth.k1 = 0.3;
  spec.pointing = {146.3578 * kDegToRad, 43.5525 * kDegToRad, -24.3 * kDegToRad};
  spec.initial = Intrinsics::FromNominal(400.0, 6.5, 4608, 3702);
  return spec;
}

inline CalibrationProblem MakeProblem(const SyntheticSpec& spec,
                                      uint64_t seed,
                                      SyntheticTruth* truth) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  truth->intrinsics = spec.truth;
  truth->cam_from_enu = CamFromEnuFromMount(spec.pointing);
  truth->noise_px.clear();
  CalibrationProblem problem;
  const Eigen::Quaterniond enu_from_cam = truth->cam_from_enu.conjugate();
  while (static_cast<int>(problem.stars.size()) < spec.n_stars) {
    const Eigen::Vector2d uv(
        spec.margin_px + u01(rng) * (spec.truth.width - 1 - 2 * spec.margin_px),
        spec.margin_px + u01(rng) * (spec.truth.height - 1 - 2 * spec.margin_px));
    const Eigen::Vector3d ray = spec.truth.CamFromImg(uv);
    if (!ray.allFinite()) continue;
    CalibrationStar star;
    star.dir_in_enu = (enu_from_cam * ray).normalized();
    const Eigen::Vector2d exact = spec.truth.ImgFromCam(truth->cam_from_enu * star.dir_in_enu);
    const Eigen::Vector2d noise(spec.sigma_px * gauss(rng), spec.sigma_px * gauss(rng));
    star.uv_px = exact + noise;
    star.sigma_px = spec.give_sigma ? spec.sigma_px : 0.0;
    star.observed_index = static_cast<int>(problem.stars.size());
    star.catalog_index = 1000 + star.observed_index;
    problem.stars.push_back(star);
    truth->noise_px.push_back(noise);
  }
  const Eigen::Vector3d axis = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
  problem.cam_from_enu =
      Eigen::Quaterniond(Eigen::AngleAxisd(spec.attitude_error_rad, axis)) * truth->cam_from_enu;
  problem.intrinsics = spec.initial;
  problem.pixel_um = 6.5;
  return problem;
}

// Camera-frame rotation vector rot with truth = exp(rot) * estimate (calibrate.h convention).
inline Eigen::Vector3d AttitudeError(const Eigen::Quaterniond& truth,
                                     const Eigen::Quaterniond& estimate) {
  const Eigen::AngleAxisd delta(truth * estimate.conjugate());
  double angle = delta.angle();
  Eigen::Vector3d axis = delta.axis();
  if (angle > kPi) angle -= kTwoPi;
  return angle * axis;
}

// RMS over a grid covering the frame of the angle between the rays of the same pixel through
// the estimated and the true model (in ENU), converted to pixels at the true |fx|.
inline double PixelToSkyRmsPx(const Intrinsics& truth_k,
                              const Eigen::Quaterniond& truth_q,
                              const Intrinsics& est_k,
                              const Eigen::Quaterniond& est_q,
                              double* max_px = nullptr) {
  double sum = 0, worst = 0;
  int count = 0;
  for (int iv = 0; iv <= 20; ++iv) {
    for (int iu = 0; iu <= 20; ++iu) {
      const Eigen::Vector2d uv(-0.5 + truth_k.width * iu / 20.0, -0.5 + truth_k.height * iv / 20.0);
      const Eigen::Vector3d a = truth_q.conjugate() * truth_k.CamFromImg(uv);
      const Eigen::Vector3d b = est_q.conjugate() * est_k.CamFromImg(uv);
      const double px = std::atan2(a.cross(b).norm(), a.dot(b)) * std::abs(truth_k.fx);
      sum += px * px;
      worst = std::max(worst, px);
      ++count;
    }
  }
  if (max_px) *max_px = worst;
  return std::sqrt(sum / count);
}

}  // namespace skyreg::calibrate_synthetic
