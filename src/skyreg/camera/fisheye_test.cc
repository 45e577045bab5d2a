// The fisheye projections of camera/intrinsics.h against an independent reference: wcslib's
// zenithal projections (ARC = equidistant, ZEA = equisolid, STG = stereographic, SIN =
// orthographic, Calabretta & Greisen 2002, evaluated by wcslib's prjs2x with r0 = f), the
// published formulas, round trips to 1e-9 px out to the edge of a 190 deg field, and the
// derivatives Ceres sees.
#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

extern "C" {
#include <wcslib/prj.h>
}

#include "skyreg/camera/intrinsics.h"
#include "skyreg/util/error.h"

namespace skyreg {
namespace {

using L = IntrinsicsLayout;

struct Case {
  Projection projection;
  const char* wcs_code;
  double max_theta_deg;  // the edge of the field the projection can hold (SIN: theta_d < 90)
};

const std::vector<Case>& Cases() {
  static const std::vector<Case> cases = {{Projection::kEquidistant, "ARC", 95.0},
                                          {Projection::kEquisolid, "ZEA", 95.0},
                                          {Projection::kStereographic, "STG", 95.0},
                                          {Projection::kOrthographic, "SIN", 85.0}};
  return cases;
}

// A 2048 x 2048 all-sky camera: f = 650 px, principal point off the centre, mild k terms.
Intrinsics Camera(Projection projection, bool with_terms) {
  Intrinsics k;
  k.width = 2048;
  k.height = 2048;
  k.fx = 650.0;
  k.fy = 650.0;
  k.cx = 1021.3;
  k.cy = 1026.8;
  k.projection = projection;
  if (with_terms) {
    k.k1 = 0.021;
    k.k2 = -0.0042;
    k.k3 = 0.0007;
  }
  return k;
}

Eigen::Vector3d RayAt(double theta_deg, double azimuth_deg) {
  const double t = theta_deg * M_PI / 180, a = azimuth_deg * M_PI / 180;
  return Eigen::Vector3d(std::sin(t) * std::cos(a), std::sin(t) * std::sin(a), std::cos(t));
}

// wcslib's image radius R (in units of r0 = f, i.e. pixels) of the native latitude 90 - t.
double WcslibRadius(const char* code, double f_px, double theta_d_deg) {
  prjprm prj;
  prjini(&prj);
  std::strcpy(prj.code, code);
  prj.r0 = f_px;  // wcslib's R is r0 times the formula in radians (ARC: r0 (90 - theta) pi/180)
  EXPECT_EQ(prjset(&prj), 0);
  const double phi = 0.0, native_theta = 90.0 - theta_d_deg;
  double x = 0, y = 0;
  int status = 0;
  EXPECT_EQ(prjs2x(&prj, 1, 1, 1, 1, &phi, &native_theta, &x, &y, &status), 0) << code;
  EXPECT_EQ(status, 0);
  prjfree(&prj);
  return std::hypot(x, y);
}

TEST(Fisheye, ProjectionsMatchWcslibZenithal) {
  for (const Case& c : Cases()) {
    for (bool with_terms : {false, true}) {
      const Intrinsics k = Camera(c.projection, with_terms);
      double worst = 0;
      for (double theta_deg = 0.0; theta_deg <= c.max_theta_deg; theta_deg += 0.5) {
        // The Kannala-Brandt term as published: theta_d = theta (1 + k1 t^2 + k2 t^4 + k3 t^6).
        const double t = theta_deg * M_PI / 180;
        const double theta_d =
            t * (1 + k.k1 * t * t + k.k2 * std::pow(t, 4) + k.k3 * std::pow(t, 6));
        const double expected_px = WcslibRadius(c.wcs_code, k.fx, theta_d * 180 / M_PI);
        for (double azimuth_deg : {0.0, 37.0, 133.0, 251.0}) {
          const Eigen::Vector2d uv = k.ImgFromCam(RayAt(theta_deg, azimuth_deg));
          ASSERT_TRUE(uv.allFinite()) << c.wcs_code << " theta " << theta_deg;
          const Eigen::Vector2d offset(uv.x() - k.cx, uv.y() - k.cy);
          worst = std::max(worst, std::abs(offset.norm() - expected_px));
          if (theta_deg > 0) {  // the image point lies in the ray's azimuth
            EXPECT_NEAR(std::atan2(offset.y(), offset.x()),
                        std::remainder(azimuth_deg, 360.0) * M_PI / 180, 1e-12);
          }
        }
      }
      EXPECT_LT(worst, 1e-9) << c.wcs_code << (with_terms ? " with k terms" : "");
      std::cout << c.wcs_code << (with_terms ? " with k terms" : "") << ": worst |r - wcslib R| "
                << worst << " px to " << c.max_theta_deg << " deg\n";
    }
  }
}

TEST(Fisheye, PublishedFormulasHandWorked) {
  // At 90 deg off the axis, f = 650 px: equidistant f pi / 2 = 1021.0176 px, equisolid
  // 2 f sin 45 deg = 919.2388 px, stereographic 2 f tan 45 deg = 1300 px, orthographic f.
  const Eigen::Vector3d side = RayAt(90.0, 0.0);
  EXPECT_NEAR(Camera(Projection::kEquidistant, false).ImgFromCam(side).x() - 1021.3, 1021.0176,
              1e-4);
  EXPECT_NEAR(Camera(Projection::kEquisolid, false).ImgFromCam(side).x() - 1021.3, 919.2388, 1e-4);
  EXPECT_NEAR(Camera(Projection::kStereographic, false).ImgFromCam(side).x() - 1021.3, 1300.0,
              1e-9);
  const Eigen::Vector3d near_side = RayAt(60.0, 0.0);  // orthographic: f sin 60 = 562.9165
  EXPECT_NEAR(Camera(Projection::kOrthographic, false).ImgFromCam(near_side).x() - 1021.3,
              562.9165, 1e-4);
  // Parity: fx < 0 mirrors u only.
  Intrinsics mirrored = Camera(Projection::kEquisolid, true);
  const Intrinsics normal = mirrored;
  mirrored.fx = -mirrored.fx;
  const Eigen::Vector3d ray = RayAt(70.0, 20.0);
  EXPECT_NEAR(mirrored.ImgFromCam(ray).x() - mirrored.cx, -(normal.ImgFromCam(ray).x() - normal.cx),
              1e-9);
  EXPECT_NEAR(mirrored.ImgFromCam(ray).y(), normal.ImgFromCam(ray).y(), 1e-12);
}

TEST(Fisheye, RoundTripsToTheEdgeOfA190DegreeField) {
  for (const Case& c : Cases()) {
    for (bool mirrored : {false, true}) {
      Intrinsics k = Camera(c.projection, true);
      if (mirrored) k.fx = -k.fx;
      double worst_px = 0, worst_rad = 0;
      for (double theta_deg = 0.0; theta_deg <= c.max_theta_deg; theta_deg += 0.25) {
        for (double azimuth_deg = 0.0; azimuth_deg < 360.0; azimuth_deg += 17.0) {
          const Eigen::Vector3d ray = RayAt(theta_deg, azimuth_deg);
          const Eigen::Vector2d uv = k.ImgFromCam(ray);
          ASSERT_TRUE(uv.allFinite()) << c.wcs_code << " theta " << theta_deg;
          const Eigen::Vector3d back = k.CamFromImg(uv);
          ASSERT_TRUE(back.allFinite()) << c.wcs_code << " theta " << theta_deg;
          worst_rad = std::max(worst_rad, std::atan2(back.cross(ray).norm(), back.dot(ray)));
          worst_px = std::max(worst_px, (k.ImgFromCam(back) - uv).norm());
        }
      }
      EXPECT_LT(worst_px, 1e-9) << c.wcs_code;
      std::cout << c.wcs_code << (mirrored ? " mirrored" : "") << ": round trip worst " << worst_px
                << " px, " << worst_rad << " rad to " << c.max_theta_deg << " deg\n";
      EXPECT_LT(worst_rad, 1e-12) << c.wcs_code;
    }
  }
}

TEST(Fisheye, ValidRegion) {
  // Equidistant with k1 = -0.2: d theta_d / d theta = 1 - 0.6 theta^2 vanishes at 74.0 deg.
  Intrinsics folding = Camera(Projection::kEquidistant, false);
  folding.k1 = -0.2;
  const auto params = folding.Params();
  EXPECT_TRUE(IsFisheyeThetaValid(params.data(), 73.9 * M_PI / 180));
  EXPECT_FALSE(IsFisheyeThetaValid(params.data(), 74.1 * M_PI / 180));
  EXPECT_TRUE(folding.ImgFromCam(RayAt(73.0, 10.0)).allFinite());
  EXPECT_FALSE(folding.ImgFromCam(RayAt(75.0, 10.0)).allFinite());
  // A fold inside [0, theta] that recovers by theta (k2 > 0) is still invalid beyond it.
  Intrinsics dip = Camera(Projection::kEquidistant, false);
  dip.k1 = -0.694444;  // slope 1 - 2.0833 s + 1.0417 s^2 = (s - 0.8)(s - 1.2) / 0.96: negative
  dip.k2 = 0.208333;   // for theta^2 in (0.8, 1.2), positive again at theta = 1.3 (s = 1.69)
  EXPECT_FALSE(IsFisheyeThetaValid(dip.Params().data(), 1.3));
  EXPECT_TRUE(IsFisheyeThetaValid(dip.Params().data(), 0.85));
  // Orthographic stops at 90 deg, the others at 180 deg.
  EXPECT_FALSE(Camera(Projection::kOrthographic, false).ImgFromCam(RayAt(90.5, 0)).allFinite());
  EXPECT_TRUE(Camera(Projection::kEquisolid, false).ImgFromCam(RayAt(179.0, 0)).allFinite());
  EXPECT_FALSE(Camera(Projection::kEquisolid, false).ImgFromCam(Eigen::Vector3d(0, 0, -1)).allFinite());
  // Pixels beyond the projection's range have no ray.
  const Intrinsics ortho = Camera(Projection::kOrthographic, false);
  EXPECT_FALSE(ortho.CamFromImg(Eigen::Vector2d(ortho.cx + 651, ortho.cy)).allFinite());
  const Intrinsics equisolid = Camera(Projection::kEquisolid, false);
  EXPECT_FALSE(equisolid.CamFromImg(Eigen::Vector2d(equisolid.cx, equisolid.cy + 1301)).allFinite());
  EXPECT_FALSE(folding.CamFromImg(Eigen::Vector2d(folding.cx + 650 * 1.2, folding.cy)).allFinite());
}

TEST(Fisheye, ImageCircleLimitsTheUsableFrame) {
  Intrinsics k = Camera(Projection::kEquisolid, false);
  k.image_circle_px = 1000;
  EXPECT_TRUE(k.IsInImage(Eigen::Vector2d(k.cx + 999, k.cy)));
  EXPECT_FALSE(k.IsInImage(Eigen::Vector2d(k.cx + 1001, k.cy)));
  EXPECT_FALSE(k.IsInImage(Eigen::Vector2d(k.cx + 995, k.cy), 10.0));
  EXPECT_FALSE(k.IsInImage(Eigen::Vector2d(10, 10)));  // a corner, inside the rectangle
  k.image_circle_px = 0;
  EXPECT_TRUE(k.IsInImage(Eigen::Vector2d(10, 10)));
}

TEST(Fisheye, ParamsCarryTheProjection) {
  const Intrinsics k = Camera(Projection::kStereographic, true);
  const auto params = k.Params();
  EXPECT_EQ(params[L::kProjection], 3.0);
  Intrinsics back;
  back.SetParams(params.data());
  EXPECT_EQ(back.projection, Projection::kStereographic);
  EXPECT_EQ(ParseProjection("equisolid"), Projection::kEquisolid);
  EXPECT_EQ(ProjectionName(Projection::kOrthographic), "orthographic");
  EXPECT_THROW(ParseProjection("fisheye", "rig.json: cameras.a.projection"), InputError);
  Intrinsics tangential = k;
  tangential.p1 = 1e-3;
  EXPECT_THROW(tangential.Check(), InputError);
  EXPECT_NE(k.ToString().find("projection=stereographic"), std::string::npos);
  EXPECT_TRUE(k.HasDistortion());
}

// Jet derivatives of ImgFromCam and CamFromImg against central differences, beyond 90 deg.
TEST(Fisheye, JetDerivativesMatchFiniteDifferences) {
  using Jet = ceres::Jet<double, L::kNumCoefficients + 3>;
  for (const Case& c : Cases()) {
    const Intrinsics k = Camera(c.projection, true);
    const auto params = k.Params();
    const Eigen::Vector3d point = RayAt(c.max_theta_deg - 4.0, 63.0) * 2.5;
    Jet jet_params[L::kNumParams], jet_point[3], jet_uv[2];
    for (int i = 0; i < L::kNumParams; ++i) {
      jet_params[i] = i < L::kNumCoefficients ? Jet(params[i], i) : Jet(params[i]);
    }
    for (int i = 0; i < 3; ++i) jet_point[i] = Jet(point[i], L::kNumCoefficients + i);
    ImgFromCam(jet_params, jet_point, jet_uv);
    for (int d = 0; d < L::kNumCoefficients + 3; ++d) {
      auto p_plus = params, p_minus = params;
      Eigen::Vector3d x_plus = point, x_minus = point;
      const double h = 1e-6;
      if (d < L::kNumCoefficients) {
        p_plus[d] += h;
        p_minus[d] -= h;
      } else {
        x_plus[d - L::kNumCoefficients] += h;
        x_minus[d - L::kNumCoefficients] -= h;
      }
      double uv_plus[2], uv_minus[2];
      ImgFromCam(p_plus.data(), x_plus.data(), uv_plus);
      ImgFromCam(p_minus.data(), x_minus.data(), uv_minus);
      for (int axis = 0; axis < 2; ++axis) {
        const double numeric = (uv_plus[axis] - uv_minus[axis]) / (2 * h);
        EXPECT_NEAR(jet_uv[axis].v[d], numeric, 1e-5 * (1 + std::abs(numeric)))
            << c.wcs_code << " d " << d << " axis " << axis;
      }
    }
    // The inverse, through the Newton iteration.
    using Jet2 = ceres::Jet<double, L::kNumCoefficients + 2>;
    double uv[2];
    ImgFromCam(params.data(), point.data(), uv);
    Jet2 jp[L::kNumParams], juv[2], jray[3];
    for (int i = 0; i < L::kNumParams; ++i) {
      jp[i] = i < L::kNumCoefficients ? Jet2(params[i], i) : Jet2(params[i]);
    }
    for (int i = 0; i < 2; ++i) juv[i] = Jet2(uv[i], L::kNumCoefficients + i);
    ASSERT_TRUE(CamFromImg(jp, juv, jray));
    for (int d = 0; d < L::kNumCoefficients + 2; ++d) {
      auto p_plus = params, p_minus = params;
      double uv_plus[2] = {uv[0], uv[1]}, uv_minus[2] = {uv[0], uv[1]};
      const double h = 1e-6;
      if (d < L::kNumCoefficients) {
        p_plus[d] += h;
        p_minus[d] -= h;
      } else {
        uv_plus[d - L::kNumCoefficients] += h;
        uv_minus[d - L::kNumCoefficients] -= h;
      }
      double ray_plus[3], ray_minus[3];
      ASSERT_TRUE(CamFromImg(p_plus.data(), uv_plus, ray_plus));
      ASSERT_TRUE(CamFromImg(p_minus.data(), uv_minus, ray_minus));
      for (int axis = 0; axis < 3; ++axis) {
        const double numeric = (ray_plus[axis] - ray_minus[axis]) / (2 * h);
        EXPECT_NEAR(jray[axis].v[d], numeric, 1e-6 * (1 + std::abs(numeric)))
            << c.wcs_code << " inverse d " << d << " axis " << axis;
      }
    }
  }
}

}  // namespace
}  // namespace skyreg
