// MapIdentificationToFrame (sub_image.h) against cameras whose truth is known: the stars of a
// true fisheye seen on a virtual pinhole, and of a frame seen on a central patch; the carried
// matches must land on the true frame stars and pixels.
#include "skyreg/solve/sub_image.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

Intrinsics Camera(int size, double f_px, Projection projection) {
  Intrinsics k;
  k.width = k.height = size;
  k.fx = k.fy = f_px;
  k.cx = k.cy = 0.5 * (size - 1);
  k.projection = projection;
  return k;
}

TEST(SubImage, VirtualPinholeMatchesLandOnTheTrueFisheyeStars) {
  // A mirrored equisolid fisheye (f 600 px) and the virtual pinhole of the same focal length;
  // stars at random within 50 deg of the axis, each the frame's observed star 3 * j + 1 (the
  // frame holds others between them), and the reference map's star 2 * j + 5.
  Intrinsics fisheye = Camera(2001, 600.0, Projection::kEquisolid);
  Intrinsics pinhole = Camera(1431, 600.0, Projection::kPerspective);
  fisheye.fx = -fisheye.fx;
  pinhole.fx = -pinhole.fx;
  std::mt19937 random(7);
  std::uniform_real_distribution<double> theta(0.0, 50.0 * kDegToRad), phi(0.0, 2.0 * kPi);
  const int n = 40;
  std::vector<Eigen::Vector3d> dirs;
  std::vector<ObservedStar> frame(3 * n + 2, ObservedStar{Eigen::Vector2d(1e4, 1e4), 0.0});
  SubImage sub;
  for (int j = 0; j < n; ++j) {
    const double t = theta(random), p = phi(random);
    dirs.emplace_back(std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t));
    frame[3 * j + 1].uv_px = fisheye.ImgFromCam(dirs.back());
    sub.observed_in_frame.push_back(3 * j + 1);
    sub.reference_in_frame.push_back(2 * j + 5);
  }
  // The identification on the pinhole, matches in reverse order, the quad on stars 0-3; the
  // predicted pixels 0.01 px off along u (a residual the carried matches must keep).
  IdentifyResult id;
  id.identified = true;
  for (int j = n - 1; j >= 0; --j) {
    IdentifyMatch m;
    m.observed_index = j;
    m.reference_index = j;
    m.predicted_uv_px = pinhole.ImgFromCam(dirs[j]) + Eigen::Vector2d(0.01, 0.0);
    id.matches.push_back(m);
  }
  id.quad.observed = {0, 1, 2, 3};
  id.quad.reference = {3, 2, 1, 0};
  MapIdentificationToFrame(
      sub,
      frame,
      [&](const Eigen::Vector2d& uv) { return fisheye.ImgFromCam(pinhole.CamFromImg(uv)); },
      &id);
  ASSERT_EQ(id.matches.size(), static_cast<size_t>(n));
  double worst_offset_px = 0;
  for (int j = 0; j < n; ++j) {
    const IdentifyMatch& m = id.matches[j];  // sorted by the frame's observed index
    EXPECT_EQ(m.observed_index, 3 * j + 1);
    EXPECT_EQ(m.reference_index, 2 * j + 5);
    const Eigen::Vector2d truth = fisheye.ImgFromCam(dirs[j]);
    // 0.01 px on the pinhole, theta off the axis, is between 0.01 x the fisheye's radial scale
    // over the pinhole's, cos(theta/2) cos(theta)^2, and 0.01 x its tangential one,
    // cos(theta) / cos(theta/2), on the fisheye (1e-6 px for the second order of 0.01 px).
    const double t = std::acos(dirs[j].z());
    const double offset_px = (m.predicted_uv_px - truth).norm();
    worst_offset_px = std::max(worst_offset_px, offset_px);
    EXPECT_GT(offset_px, 0.01 * std::cos(0.5 * t) * std::cos(t) * std::cos(t) - 1e-6) << j;
    EXPECT_LT(offset_px, 0.01 * std::cos(t) / std::cos(0.5 * t) + 1e-6) << j;
    EXPECT_NEAR(m.residual_px, offset_px, 1e-9) << j;  // against the frame's own star
  }
  EXPECT_GT(worst_offset_px, 0.0095);  // near the axis the two cameras' scales agree
  EXPECT_EQ(id.quad.observed, (std::array<int, 4>{1, 4, 7, 10}));
  EXPECT_EQ(id.quad.reference, (std::array<int, 4>{11, 9, 7, 5}));
}

TEST(SubImage, PatchMatchesWithoutReferenceStarsMoveByThePatchOrigin) {
  // A central patch of a 1600 x 1200 frame, origin (500, 300); its stars are frame stars 5, 2, 9
  // (a blind patch's order, point-like stars first); matches name no reference-map star.
  std::vector<ObservedStar> frame(10);
  for (int i = 0; i < 10; ++i) frame[i].uv_px = Eigen::Vector2d(510.0 + 37.0 * i, 320.0 + 11.0 * i);
  const Eigen::Vector2d origin(500.0, 300.0);
  SubImage sub;
  sub.observed_in_frame = {5, 2, 9};
  IdentifyResult id;
  for (int i = 0; i < 3; ++i) {
    IdentifyMatch m;
    m.observed_index = i;
    m.predicted_uv_px = frame[sub.observed_in_frame[i]].uv_px - origin + Eigen::Vector2d(0.0, 0.5);
    m.residual_px = 99.0;  // whatever the patch said, the frame's residual replaces it
    id.matches.push_back(m);
  }
  MapIdentificationToFrame(
      sub, frame, [&](const Eigen::Vector2d& uv) { return Eigen::Vector2d(uv + origin); }, &id);
  ASSERT_EQ(id.matches.size(), 3u);
  const int expected[] = {2, 5, 9};
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(id.matches[k].observed_index, expected[k]);
    EXPECT_EQ(id.matches[k].reference_index, -1);
    EXPECT_LT((id.matches[k].predicted_uv_px - frame[expected[k]].uv_px - Eigen::Vector2d(0.0, 0.5))
                  .norm(),
              1e-12);
    EXPECT_NEAR(id.matches[k].residual_px, 0.5, 1e-12);
  }
  EXPECT_EQ(id.quad.observed, (std::array<int, 4>{-1, -1, -1, -1}));
}

TEST(SubImage, AnIndexOutsideItsTableIsAnInternalError) {
  std::vector<ObservedStar> frame(4);
  SubImage sub;
  sub.observed_in_frame = {0, 1};
  IdentifyResult id;
  id.matches.push_back(IdentifyMatch{2, -1, 0.0, Eigen::Vector2d::Zero()});
  auto identity = [](const Eigen::Vector2d& uv) { return uv; };
  EXPECT_THROW(MapIdentificationToFrame(sub, frame, identity, &id), InternalError);
  id.matches[0] = IdentifyMatch{1, 0, 0.0, Eigen::Vector2d::Zero()};  // no reference table
  EXPECT_THROW(MapIdentificationToFrame(sub, frame, identity, &id), InternalError);
}

}  // namespace
}  // namespace skyreg
