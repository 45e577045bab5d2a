// The one refit of identification (refit.h) against a known camera: stars rendered through a
// true rotation, focal length and k1 (Brown, camera/intrinsics.h's formula written out here),
// the refit started from a perturbed hypothesis.
#include "skyreg/identify/refit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "eval/testing/matchers.h"
#include "skyreg/identify/verify.h"

namespace skyreg::identify_internal {
namespace {

using testing::RotationNear;

struct Scene {
  Eigen::Matrix3d cam_from_ref;
  Intrinsics camera;
  std::vector<Eigen::Vector3d> dir;
  std::vector<Eigen::Vector2d> uv;
};

// A 2000 x 1500 px frame of f = 1500 px (67 x 53 deg), `n` stars spread over it, projected
// by hand: xn = x/z, r2 = xn^2 + yn^2, u = cx + fx xn (1 + k1 r2), v = cy + fy yn (1 + k1 r2).
Scene MakeScene(int n, int parity, double k1, double noise_px, unsigned seed) {
  Scene s;
  s.cam_from_ref = (Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized())).toRotationMatrix();
  s.camera.width = 2000;
  s.camera.height = 1500;
  s.camera.fx = parity * 1500.0;
  s.camera.fy = 1500.0;
  s.camera.cx = 999.5;
  s.camera.cy = 749.5;
  s.camera.k1 = k1;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.6, 0.6), v(-0.45, 0.45);
  std::normal_distribution<double> noise(0.0, noise_px);
  for (int i = 0; i < n; ++i) {
    const double xn = u(rng), yn = v(rng);
    const double radial = 1.0 + k1 * (xn * xn + yn * yn);
    s.uv.emplace_back(s.camera.cx + s.camera.fx * xn * radial + noise(rng),
                      s.camera.cy + s.camera.fy * yn * radial + noise(rng));
    s.dir.push_back(s.cam_from_ref.transpose() * Eigen::Vector3d(xn, yn, 1).normalized());
  }
  return s;
}

TEST(RefitCamera, RecoversRotationFocalAndK1FromAPerturbedStart) {
  for (int parity : {1, -1}) {
    const Scene s = MakeScene(60, parity, -0.08, 0.0, 7);
    Eigen::Matrix3d rot =
        Eigen::AngleAxisd(2e-3, Eigen::Vector3d(0.3, -1, 0.2).normalized()).toRotationMatrix() *
        s.cam_from_ref;
    Intrinsics cam = s.camera;
    cam.fx *= 1.01;
    cam.fy *= 1.01;
    cam.k1 = 0;
    RefitOptions options;
    options.fit_k1 = true;
    const double rms = RefitCamera(s.dir, s.uv, &rot, &cam, options);
    EXPECT_LT(rms, 1e-6) << "parity " << parity;
    EXPECT_THAT(rot, RotationNear(s.cam_from_ref, 1e-9));
    EXPECT_NEAR(cam.fx, s.camera.fx, 1e-6);
    EXPECT_NEAR(cam.fy, s.camera.fy, 1e-6);
    EXPECT_NEAR(cam.k1, -0.08, 1e-9);
    EXPECT_EQ(cam.cx, s.camera.cx);  // held
    EXPECT_EQ(cam.cy, s.camera.cy);
  }
}

TEST(RefitCamera, CauchyLossKeepsTheTruthAgainstChanceMatches) {
  // 80 true pairs with 0.3 px noise, of which 12 are replaced by chance pairs 5-15 px farther
  // from the centre (they pull the focal length up). The robust fit stays where the plain fit
  // of the clean pairs is; the plain fit of the contaminated pairs is pulled by pixels.
  const Scene clean = MakeScene(80, 1, 0.0, 0.3, 11);
  Scene s = clean;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> off(5.0, 15.0);
  for (int i = 0; i < 12; ++i) {
    Eigen::Vector2d& uv = s.uv[i * 6 + 1];
    const Eigen::Vector2d radial = (uv - Eigen::Vector2d(s.camera.cx, s.camera.cy)).normalized();
    uv += off(rng) * radial;
  }
  auto fit = [](const Scene& scene, double robust_px) {
    Eigen::Matrix3d rot = scene.cam_from_ref;
    Intrinsics cam = scene.camera;
    cam.fx *= 0.995;
    cam.fy *= 0.995;
    RefitOptions options;
    options.robust_px = robust_px;
    const double rms = RefitCamera(scene.dir, scene.uv, &rot, &cam, options);
    return std::make_pair(cam.fy, rms);
  };
  const auto [clean_fy, clean_rms] = fit(clean, 0.0);
  const auto [robust_fy, robust_rms] = fit(s, 1.5);
  const auto [plain_fy, plain_rms] = fit(s, 0.0);
  EXPECT_NEAR(clean_fy, 1500.0, 0.3);  // the noise alone: ~0.1 px of focal length
  EXPECT_NEAR(robust_fy, clean_fy, 0.15);
  EXPECT_GT(plain_fy - clean_fy, 2.0);
  // The robust rms of the true pairs' noise: 0.3 px per axis, Rayleigh norms, rms 0.42 px.
  EXPECT_NEAR(clean_rms, 0.3 * std::sqrt(2.0), 0.08);
  EXPECT_NEAR(robust_rms, 0.3 * std::sqrt(2.0), 0.1);
  EXPECT_GT(plain_rms, robust_rms);
}

TEST(RefitCamera, TooFewPairsInFrontLeaveTheInputs) {
  Scene s = MakeScene(3, 1, 0.0, 0.0, 3);
  s.dir[0] = -s.dir[0];  // behind the camera
  s.dir[1] = -s.dir[1];
  Eigen::Matrix3d rot = s.cam_from_ref;
  Intrinsics cam = s.camera;
  cam.fy *= 1.1;
  const Intrinsics before = cam;
  RefitCamera(s.dir, s.uv, &rot, &cam);
  EXPECT_EQ(cam.fy, before.fy);
  EXPECT_EQ(RefitCamera({}, {}, &rot, &cam), 0.0);
}

// Leave-one-out: a pair displaced by a known offset among exact pairs. The plain refit pulls
// toward it (its own residual shrinks below the offset); its leave-one-out residual is the
// offset, the exact pairs' stay small. Seven pairs, as on a star tracker's sparse frame.
TEST(LeaveOneOutResidualsPx, ShowsADisplacedPairAtItsOwnOffset) {
  Scene s = MakeScene(7, 1, 0.0, 0.0, 21);
  const Eigen::Vector2d offset(1.2, -1.6);  // 2 px
  s.uv[5] += offset;
  Eigen::Matrix3d rot =
      Eigen::AngleAxisd(1e-3, Eigen::Vector3d(1, 0.5, -0.2).normalized()).toRotationMatrix() * s.cam_from_ref;
  Intrinsics cam = s.camera;
  cam.fx *= 0.995;
  cam.fy *= 0.995;
  const std::vector<int> left_out = {4, 5, 6};
  const std::vector<double> loo = LeaveOneOutResidualsPx(s.dir, s.uv, rot, cam, left_out);
  ASSERT_EQ(loo.size(), 3u);
  EXPECT_NEAR(loo[1], 2.0, 1e-6);  // pair 5: the other six are exact
  // Pairs 4 and 6 are predicted by fits that hold the displaced pair: pulled, but by less than
  // the offset.
  EXPECT_GT(loo[0], 1e-3);
  EXPECT_LT(loo[0], 2.0);
  // The plain refit on all seven leaves pair 5 closer than its offset.
  Eigen::Matrix3d rot_all = rot;
  Intrinsics cam_all = cam;
  RefitCamera(s.dir, s.uv, &rot_all, &cam_all);
  EXPECT_LT((cam_all.ImgFromCam(rot_all * s.dir[5]) - s.uv[5]).norm(), 1.9);
  // Inputs unchanged; an exact scene has zero leave-one-out residuals.
  const Scene exact = MakeScene(7, -1, 0.0, 0.0, 22);
  for (double r : LeaveOneOutResidualsPx(exact.dir, exact.uv, exact.cam_from_ref, exact.camera, left_out))
    EXPECT_LT(r, 1e-6);
}

}  // namespace
}  // namespace skyreg::identify_internal
