// Tests of camera/pointing.h. Every expected vector below is worked by hand from the text of
// CONVENTIONS.md (the arithmetic is written next to it), not taken from the code under test.
#include "skyreg/camera/pointing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

constexpr double kDeg = kDegToRad;
// Tolerance for vectors built from a few sines and cosines: a few ulp of 1.
constexpr double kVecTol = 1e-15;

void ExpectVecNear(const Eigen::Vector3d& actual, const Eigen::Vector3d& expected, double tol) {
  EXPECT_NEAR((actual - expected).norm(), 0.0, tol)
      << "actual " << actual.transpose() << " expected " << expected.transpose();
}

// Rows of cam_from_frame: the camera axes expressed in the frame.
Eigen::Vector3d Axis(const Eigen::Quaterniond& cam_from_frame, int row) {
  return cam_from_frame.toRotationMatrix().row(row).transpose();
}

// Directions straight from the convention text: ENU (sin A cos h, cos A cos h, sin h) and
// ICRS (cos d cos a, cos d sin a, sin d).
Eigen::Vector3d Enu(double az_rad, double el_rad) {
  return {
      std::sin(az_rad) * std::cos(el_rad), std::cos(az_rad) * std::cos(el_rad), std::sin(el_rad)};
}
Eigen::Vector3d Icrs(double ra_rad, double dec_rad) {
  return {std::cos(dec_rad) * std::cos(ra_rad),
          std::cos(dec_rad) * std::sin(ra_rad),
          std::sin(dec_rad)};
}

Intrinsics TestCamera() {
  Intrinsics intrinsics;
  intrinsics.width = 1001;
  intrinsics.height = 801;
  intrinsics.fx = 1000;
  intrinsics.fy = 1000;
  intrinsics.cx = 500;
  intrinsics.cy = 400;
  return intrinsics;
}

TEST(MountPointing, Az90El0Roll0HandWorked) {
  // A = 90, h = 0: x0 = (cos 90, -sin 90, 0) = (0, -1, 0) south; z0 = (1, 0, 0) east;
  // y0 = (sin A sin h, cos A sin h, -cos h) = (0, 0, -1) down. Facing east, +x (image-right)
  // is south and image-up (-y) is the zenith.
  const Eigen::Quaterniond cam_from_enu = CamFromEnuFromMount({90 * kDeg, 0, 0});
  ExpectVecNear(Axis(cam_from_enu, 0), {0, -1, 0}, kVecTol);
  ExpectVecNear(Axis(cam_from_enu, 1), {0, 0, -1}, kVecTol);
  ExpectVecNear(Axis(cam_from_enu, 2), {1, 0, 0}, kVecTol);
  // target_from_source: the boresight direction maps to camera +z.
  ExpectVecNear(cam_from_enu * Enu(90 * kDeg, 0), {0, 0, 1}, kVecTol);
  // A star at az 91 el 0: d = (sin 91, cos 91, 0) = (cos 1, -sin 1, 0); camera
  // (x0.d, y0.d, z0.d) = (sin 1, 0, cos 1): u = cx + fx tan 1 deg = 500 + 17.4550649 (right).
  // A star at az 90 el 1: d = (cos 1, 0, sin 1); camera (0, -sin 1, cos 1): v = 400 - 17.455
  // (above centre).
  const Intrinsics camera = TestCamera();
  const Eigen::Vector2d right = camera.ImgFromCam(cam_from_enu * Enu(91 * kDeg, 0));
  EXPECT_NEAR(right.x(), 517.4550649282176, 1e-9);  // 1e-9 px: double rounding at u ~ 500
  EXPECT_NEAR(right.y(), 400.0, 1e-9);
  const Eigen::Vector2d up = camera.ImgFromCam(cam_from_enu * Enu(90 * kDeg, 1 * kDeg));
  EXPECT_NEAR(up.x(), 500.0, 1e-9);
  EXPECT_NEAR(up.y(), 382.5449350717824, 1e-9);
}

TEST(MountPointing, BoresightIsTheAzElDirection) {
  // ENU direction of az 225, el 30: (sin225 cos30, cos225 cos30, sin30) =
  // (-0.70711 * 0.86603, -0.70711 * 0.86603, 0.5) = (-0.612372, -0.612372, 0.5): south-west, up.
  const Eigen::Quaterniond cam_from_enu = CamFromEnuFromMount({225 * kDeg, 30 * kDeg, 0.7});
  ExpectVecNear(Axis(cam_from_enu, 2), {-0.6123724356957945, -0.6123724356957945, 0.5}, kVecTol);
  const MountPointing back = MountFromCamFromEnu(cam_from_enu);
  EXPECT_NEAR(back.az_rad, 225 * kDeg, 1e-14);  // a few ulp of atan2
  EXPECT_NEAR(back.el_rad, 30 * kDeg, 1e-14);
  EXPECT_NEAR(back.roll_rad, 0.7, 1e-14);
}

TEST(MountPointing, Az0El0Roll30HandWorked) {
  // A = 0, h = 0: x0 = (1, 0, 0) east, y0 = (0, 0, -1) down, z0 = (0, 1, 0) north.
  // t = 30: x = cos30 x0 + sin30 y0 = (0.866025, 0, -0.5); y = -sin30 x0 + cos30 y0 =
  // (-0.5, 0, -0.866025). Star at az 0 el 1: d = (0, cos 1, sin 1):
  //   x.d = -0.5 sin 1, y.d = -0.866025 sin 1, z.d = cos 1
  //   u = 500 + 1000 * (-0.5 tan 1) = 491.27247, v = 400 - 866.025 tan 1 = 384.88347.
  const Eigen::Quaterniond cam_from_enu = CamFromEnuFromMount({0, 0, 30 * kDeg});
  ExpectVecNear(Axis(cam_from_enu, 0), {0.8660254037844386, 0, -0.5}, kVecTol);
  ExpectVecNear(Axis(cam_from_enu, 1), {-0.5, 0, -0.8660254037844386}, kVecTol);
  ExpectVecNear(Axis(cam_from_enu, 2), {0, 1, 0}, kVecTol);
  const Eigen::Vector2d uv = TestCamera().ImgFromCam(cam_from_enu * Enu(0, 1 * kDeg));
  EXPECT_NEAR(uv.x(), 491.2724675358912, 1e-9);  // 1e-9 px: double rounding at u ~ 500
  EXPECT_NEAR(uv.y(), 384.8834703474568, 1e-9);
}

TEST(MountPointing, WorkedRollCheck) {
  // CONVENTIONS.md: a star right of centre at roll 0 appears ABOVE centre (smaller v) at roll
  // +90 deg. At roll 90: x = y0, y = -x0, so a star at z0 + e x0 has camera (0, -e, 1).
  // Checked at the paper's Orion pointing (az 146.3578, el 43.5525).
  const double az = 146.3578 * kDeg, el = 43.5525 * kDeg;
  const Eigen::Vector3d z0 = Enu(az, el);
  const Eigen::Vector3d x0(std::cos(az), -std::sin(az), 0);
  const Eigen::Vector3d star = (z0 + 0.01 * x0).normalized();
  const Intrinsics camera = TestCamera();
  const Eigen::Vector2d at_roll0 = camera.ImgFromCam(CamFromEnuFromMount({az, el, 0}) * star);
  EXPECT_GT(at_roll0.x(), camera.cx + 9.0);  // right of centre: fx * 0.01 = 10 px
  EXPECT_NEAR(at_roll0.y(), camera.cy, 1e-9);
  const Eigen::Vector2d at_roll90 =
      camera.ImgFromCam(CamFromEnuFromMount({az, el, 90 * kDeg}) * star);
  EXPECT_NEAR(at_roll90.x(), camera.cx, 1e-9);
  EXPECT_LT(at_roll90.y(), camera.cy - 9.0);  // above centre
  EXPECT_NEAR(at_roll90.y(), camera.cy - 10.0, 1e-9);
}

TEST(MountPointing, ZenithHasRollZeroConvention) {
  // A = 0, h = 90: x0 = (1, 0, 0) east, y0 = (0, 1, 0) north, z0 up: image-up is south.
  const Eigen::Quaterniond zenith = CamFromEnuFromMount({0, 90 * kDeg, 0});
  ExpectVecNear(Axis(zenith, 0), {1, 0, 0}, kVecTol);
  ExpectVecNear(Axis(zenith, 1), {0, 1, 0}, kVecTol);
  // At the zenith x = (cos(A - t), -sin(A - t), 0): (A 0, t 30) is the same attitude as
  // (A 330, t 0), which is what the inverse returns.
  const Eigen::Quaterniond rolled = CamFromEnuFromMount({0, 90 * kDeg, 30 * kDeg});
  const MountPointing back = MountFromCamFromEnu(rolled);
  EXPECT_NEAR(back.az_rad, 330 * kDeg, 1e-12);  // 1e-12: quaternion -> matrix rounding
  EXPECT_NEAR(back.el_rad, 90 * kDeg, 1e-12);
  EXPECT_EQ(back.roll_rad, 0.0);
  EXPECT_LT(RotationAngleBetween(CamFromEnuFromMount(back), rolled), 1e-14);
  // Nadir: x = (cos(A + t), -sin(A + t), 0): (A 10, t 20) comes back as (A 30, t 0).
  const MountPointing nadir =
      MountFromCamFromEnu(CamFromEnuFromMount({10 * kDeg, -90 * kDeg, 20 * kDeg}));
  EXPECT_NEAR(nadir.az_rad, 30 * kDeg, 1e-12);
  EXPECT_EQ(nadir.roll_rad, 0.0);
}

TEST(EquatorialPointing, Ra0Dec0Roll0EastLeftNorthUp) {
  // ra 0, dec 0: z0 = (1, 0, 0); x0 = (sin 0, -cos 0, 0) = (0, -1, 0) (toward ra 270, i.e.
  // decreasing ra); y0 = (0, 0, -1) (south). Star at ra 1: d = (cos 1, sin 1, 0), camera
  // (-sin 1, 0, cos 1): u = 500 - 17.455 (east is left). Star at dec 1: d = (cos 1, 0, sin 1),
  // camera (0, -sin 1, cos 1): v = 400 - 17.455 (north is up).
  const Eigen::Quaterniond cam_from_icrs = CamFromIcrsFromEquatorial({0, 0, 0});
  ExpectVecNear(Axis(cam_from_icrs, 0), {0, -1, 0}, kVecTol);
  ExpectVecNear(Axis(cam_from_icrs, 1), {0, 0, -1}, kVecTol);
  ExpectVecNear(Axis(cam_from_icrs, 2), {1, 0, 0}, kVecTol);
  const Intrinsics camera = TestCamera();
  const Eigen::Vector2d east = camera.ImgFromCam(cam_from_icrs * Icrs(1 * kDeg, 0));
  EXPECT_NEAR(east.x(), 482.5449350717824, 1e-9);
  EXPECT_NEAR(east.y(), 400.0, 1e-9);
  const Eigen::Vector2d north = camera.ImgFromCam(cam_from_icrs * Icrs(0, 1 * kDeg));
  EXPECT_NEAR(north.x(), 500.0, 1e-9);
  EXPECT_NEAR(north.y(), 382.5449350717824, 1e-9);
}

TEST(EquatorialPointing, Ra0Dec0Roll90NorthLeft) {
  // Roll +90: x = y0 = (0, 0, -1) (south), y = -x0 = (0, 1, 0) (toward ra 90, east), so
  // image-up (-y) is west. Star at dec 1: camera (x.d, y.d, z.d) = (-sin 1, 0, cos 1):
  // u = 500 - 17.455 (north is left). Star at ra 1: (0, sin 1, cos 1): v = 400 + 17.455
  // (east is down).
  const Eigen::Quaterniond cam_from_icrs = CamFromIcrsFromEquatorial({0, 0, 90 * kDeg});
  const Intrinsics camera = TestCamera();
  const Eigen::Vector2d north = camera.ImgFromCam(cam_from_icrs * Icrs(0, 1 * kDeg));
  EXPECT_NEAR(north.x(), 482.5449350717824, 1e-9);
  EXPECT_NEAR(north.y(), 400.0, 1e-9);
  const Eigen::Vector2d east = camera.ImgFromCam(cam_from_icrs * Icrs(1 * kDeg, 0));
  EXPECT_NEAR(east.x(), 500.0, 1e-9);
  EXPECT_NEAR(east.y(), 417.4550649282176, 1e-9);
}

TEST(EquatorialPointing, Ra90Dec45HandWorked) {
  // ra 90, dec 45: x0 = (sin 90, -cos 90, 0) = (1, 0, 0); z0 = (0, cos45, sin45);
  // y0 = (sin45 cos90, sin45 sin90, -cos45) = (0, 0.7071, -0.7071).
  const double h = std::sqrt(0.5);
  const Eigen::Quaterniond cam_from_icrs = CamFromIcrsFromEquatorial({90 * kDeg, 45 * kDeg, 0});
  ExpectVecNear(Axis(cam_from_icrs, 0), {1, 0, 0}, kVecTol);
  ExpectVecNear(Axis(cam_from_icrs, 1), {0, h, -h}, kVecTol);
  ExpectVecNear(Axis(cam_from_icrs, 2), {0, h, h}, kVecTol);
}

TEST(EquatorialPointing, IsTheMountConstructionWithAzimuth90MinusRa) {
  // Derived in pointing.h: the equatorial basis is the mount basis with A = 90 - ra, h = dec.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (int trial = 0; trial < 100; ++trial) {
    const EquatorialPointing eq{
        kPi * (1 + uniform(rng)), 0.5 * kPi * uniform(rng), kPi * uniform(rng)};
    const Eigen::Quaterniond a = CamFromIcrsFromEquatorial(eq);
    const Eigen::Quaterniond b =
        CamFromEnuFromMount({0.5 * kPi - eq.ra_rad, eq.dec_rad, eq.roll_rad});
    EXPECT_LT(RotationAngleBetween(a, b), 1e-14);  // same matrix up to rounding
  }
}

TEST(EquatorialPointing, PoleHasRollZeroConvention) {
  // dec 90: x = (sin(ra + t), -cos(ra + t), 0), so (ra 10, t 20) returns as (ra 30, t 0).
  const Eigen::Quaterniond pole = CamFromIcrsFromEquatorial({10 * kDeg, 90 * kDeg, 20 * kDeg});
  const EquatorialPointing back = EquatorialFromCamFromIcrs(pole);
  EXPECT_NEAR(back.ra_rad, 30 * kDeg, 1e-12);
  EXPECT_NEAR(back.dec_rad, 90 * kDeg, 1e-12);
  EXPECT_EQ(back.roll_rad, 0.0);
  EXPECT_LT(RotationAngleBetween(CamFromIcrsFromEquatorial(back), pole), 1e-14);
  // dec -90: x = (sin(ra - t), -cos(ra - t), 0): (ra 50, t 20) returns as (ra 30, t 0).
  const EquatorialPointing south =
      EquatorialFromCamFromIcrs(CamFromIcrsFromEquatorial({50 * kDeg, -90 * kDeg, 20 * kDeg}));
  EXPECT_NEAR(south.ra_rad, 30 * kDeg, 1e-12);
  EXPECT_EQ(south.roll_rad, 0.0);
}

TEST(Pointing, RoundTripsOverRandomCases) {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    // Away from the poles (|el| < 89.9 deg) the angles themselves come back.
    const MountPointing mount{
        kPi * (1 + uniform(rng)), 89.9 * kDeg * uniform(rng), kPi * uniform(rng)};
    const MountPointing mount_back = MountFromCamFromEnu(CamFromEnuFromMount(mount));
    // 1e-11 rad: atan2 of quaternion-derived matrix entries, amplified by 1/cos(el) <= 573.
    EXPECT_NEAR(WrapPi(mount_back.az_rad - mount.az_rad), 0.0, 1e-11);
    EXPECT_NEAR(mount_back.el_rad, mount.el_rad, 1e-11);
    EXPECT_NEAR(WrapPi(mount_back.roll_rad - mount.roll_rad), 0.0, 1e-11);
    const EquatorialPointing eq{
        kPi * (1 + uniform(rng)), 89.9 * kDeg * uniform(rng), kPi * uniform(rng)};
    const EquatorialPointing eq_back = EquatorialFromCamFromIcrs(CamFromIcrsFromEquatorial(eq));
    EXPECT_NEAR(WrapPi(eq_back.ra_rad - eq.ra_rad), 0.0, 1e-11);
    EXPECT_NEAR(eq_back.dec_rad, eq.dec_rad, 1e-11);
    EXPECT_NEAR(WrapPi(eq_back.roll_rad - eq.roll_rad), 0.0, 1e-11);
    EXPECT_GE(mount_back.az_rad, 0.0);
    EXPECT_LT(mount_back.az_rad, kTwoPi);
    // Any attitude, poles included: quaternion -> angles -> quaternion is the same rotation.
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(uniform(rng), uniform(rng), uniform(rng), uniform(rng)).normalized();
    EXPECT_LT(RotationAngleBetween(CamFromEnuFromMount(MountFromCamFromEnu(q)), q), 1e-13);
    EXPECT_LT(RotationAngleBetween(CamFromIcrsFromEquatorial(EquatorialFromCamFromIcrs(q)), q),
              1e-13);
  }
  // Within and just outside kPoleTolerance of the zenith the attitude still comes back.
  for (double off_rad : {0.0, 1e-13, 1e-12, 1e-11, 1e-9, 1e-6}) {
    const Eigen::Quaterniond q = CamFromEnuFromMount({1.0, 0.5 * kPi - off_rad, 0.3});
    EXPECT_LT(RotationAngleBetween(CamFromEnuFromMount(MountFromCamFromEnu(q)), q), 1e-13)
        << off_rad;
  }
}

TEST(MountOffset, HandWorkedAtAz90El0) {
  // Mount at az 90 el 0 roll 0 (x0 south, y0 down, z0 east). pan 1 deg: the boresight in the
  // mount frame is Ry(1) z = (sin 1, 0, cos 1), in ENU sin 1 (0,-1,0) + cos 1 (1,0,0) =
  // (cos 1, -sin 1, 0) = direction of az 91 el 0. tilt 1 deg: Rx(1) z = (0, -sin 1, cos 1),
  // in ENU -sin 1 (0,0,-1) + cos 1 (1,0,0) = (cos 1, 0, sin 1) = az 90 el 1.
  const Eigen::Quaterniond mount_from_enu = CamFromEnuFromMount({90 * kDeg, 0, 0});
  const Eigen::Quaterniond panned = CamFromMount({1 * kDeg, 0, 0}) * mount_from_enu;
  ExpectVecNear(Axis(panned, 2), {std::cos(1 * kDeg), -std::sin(1 * kDeg), 0}, kVecTol);
  const Eigen::Quaterniond tilted = CamFromMount({0, 1 * kDeg, 0}) * mount_from_enu;
  ExpectVecNear(Axis(tilted, 2), {std::cos(1 * kDeg), 0, std::sin(1 * kDeg)}, kVecTol);
}

TEST(MountOffset, PanAtElevation60IsNotAnAzimuthShift) {
  // Mount at az 0 el 60 roll 0: x0 = (1, 0, 0), z0 = (0, cos60, sin60). pan 1 deg puts the
  // boresight at sin1 x0 + cos1 z0 = (sin1, 0.5 cos1, 0.866025 cos1): az = atan2(sin1,
  // 0.5 cos1) = 1.99939 deg, el = asin(0.866025 cos1) = 59.98489 deg. A pan is an angle on the
  // sky along the image x axis, about 1 / cos(el) times as much azimuth.
  const Eigen::Quaterniond cam_from_enu =
      CamFromMount({1 * kDeg, 0, 0}) * CamFromEnuFromMount({0, 60 * kDeg, 0});
  const MountPointing pointing = MountFromCamFromEnu(cam_from_enu);
  EXPECT_NEAR(pointing.az_rad / kDeg, 1.9993911360601413, 1e-12);  // 1e-12 deg: rounding
  EXPECT_NEAR(pointing.el_rad / kDeg, 59.98488884027578, 1e-12);
}

TEST(MountOffset, AtElevationZeroIsAnAzElRollShift) {
  // For a mount at (A, 0, 0) the offset camera is exactly the mount pointing
  // (A + pan, tilt, roll): the az-el-roll gimbal in body axes is Ry(A) Rx(h) Rz(t) (pointing.h).
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (int trial = 0; trial < 100; ++trial) {
    const double az = kPi * (1 + uniform(rng));
    const MountOffset offset{0.2 * uniform(rng), 0.2 * uniform(rng), 0.5 * uniform(rng)};
    const Eigen::Quaterniond cam_from_enu = CamFromMount(offset) * CamFromEnuFromMount({az, 0, 0});
    const Eigen::Quaterniond expected =
        CamFromEnuFromMount({az + offset.pan_rad, offset.tilt_rad, offset.roll_rad});
    EXPECT_LT(RotationAngleBetween(cam_from_enu, expected), 1e-14);
  }
  // A pure roll offset adds to the mount roll at any pointing.
  const Eigen::Quaterniond a = CamFromMount({0, 0, 0.25}) * CamFromEnuFromMount({1.0, 0.7, 0.1});
  EXPECT_LT(RotationAngleBetween(a, CamFromEnuFromMount({1.0, 0.7, 0.35})), 1e-14);
}

TEST(MountOffset, RoundTrip) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (int trial = 0; trial < 500; ++trial) {
    const MountOffset offset{kPi * uniform(rng), 1.5 * uniform(rng), kPi * uniform(rng)};
    const MountOffset back = MountOffsetFromCamFromMount(CamFromMount(offset));
    // 1e-12 rad: atan2 of rotation-matrix entries, cos(tilt) >= cos(1.5) = 0.07.
    EXPECT_NEAR(WrapPi(back.pan_rad - offset.pan_rad), 0.0, 1e-12);
    EXPECT_NEAR(back.tilt_rad, offset.tilt_rad, 1e-12);
    EXPECT_NEAR(WrapPi(back.roll_rad - offset.roll_rad), 0.0, 1e-12);
  }
}

}  // namespace
}  // namespace skyreg
