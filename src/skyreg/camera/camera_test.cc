#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/intrinsics_params.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using L = IntrinsicsLayout;

struct Config {
  std::string name;
  Intrinsics intrinsics;
};

// A wide-field camera (half-diagonal about 35 deg) with every distortion configuration, plus
// the paper's long-lens camera (Canon 1DC + 400 mm, calibrated f = 393.02 mm, 6.5 um pixels).
std::vector<Config> AllConfigs() {
  Intrinsics wide;
  wide.width = 1000;
  wide.height = 800;
  wide.fx = 900.0;
  wide.fy = 905.0;
  wide.cx = 510.3;
  wide.cy = 395.7;
  std::vector<Config> configs;
  configs.push_back({"pinhole", wide});
  Intrinsics k1 = wide;
  k1.k1 = -0.12;
  configs.push_back({"k1", k1});
  Intrinsics k12 = k1;
  k12.k2 = 0.03;
  configs.push_back({"k1k2", k12});
  Intrinsics k123 = k12;
  k123.k3 = -0.008;
  configs.push_back({"k1k2k3", k123});
  Intrinsics tangential = wide;
  tangential.p1 = 1.5e-3;
  tangential.p2 = -2.0e-3;
  configs.push_back({"p1p2", tangential});
  Intrinsics all = k123;
  all.p1 = 1.5e-3;
  all.p2 = -2.0e-3;
  configs.push_back({"all", all});
  Intrinsics mirrored = all;
  mirrored.fx = -mirrored.fx;
  configs.push_back({"all_mirrored", mirrored});
  Intrinsics paper = Intrinsics::FromNominal(393.02, 6.5, 4608, 3702);
  paper.k1 = 0.4;  // strong for a 400 mm lens, so the distortion is visible at all
  paper.cx += 12.5;
  configs.push_back({"paper_400mm", paper});
  Intrinsics paper_mirrored = paper;
  paper_mirrored.fx = -paper_mirrored.fx;
  configs.push_back({"paper_400mm_mirrored", paper_mirrored});
  return configs;
}

TEST(Intrinsics, FromNominalUsesDataSheetFormula) {
  const Intrinsics intrinsics = Intrinsics::FromNominal(400.0, 6.5, 4608, 3702);
  // fx_px = focal_mm / pixel_um * 1000 (CONVENTIONS.md "Units"): 400 / 6.5 * 1000.
  EXPECT_DOUBLE_EQ(intrinsics.fx, 61538.461538461539);
  EXPECT_DOUBLE_EQ(intrinsics.fy, 61538.461538461539);
  // Principal point at the image centre, 0-based pixel centres: ((4608-1)/2, (3702-1)/2).
  EXPECT_DOUBLE_EQ(intrinsics.cx, 2303.5);
  EXPECT_DOUBLE_EQ(intrinsics.cy, 1850.5);
  EXPECT_EQ(intrinsics.Parity(), 1);
  EXPECT_FALSE(intrinsics.HasDistortion());
  EXPECT_THROW(Intrinsics::FromNominal(0.0, 6.5, 10, 10), InputError);
  EXPECT_THROW(Intrinsics::FromNominal(400.0, -1.0, 10, 10), InputError);
  EXPECT_THROW(Intrinsics::FromNominal(400.0, 6.5, 0, 10), InputError);
}

TEST(Intrinsics, PinholeHandWorked) {
  // u = fx x/z + cx, v = fy y/z + cy: (0.1, -0.2, 2) -> (1000*0.05 + 500, 1000*-0.1 + 400).
  Intrinsics intrinsics;
  intrinsics.width = 1001;
  intrinsics.height = 801;
  intrinsics.fx = 1000;
  intrinsics.fy = 1000;
  intrinsics.cx = 500;
  intrinsics.cy = 400;
  const Eigen::Vector2d uv = intrinsics.ImgFromCam(Eigen::Vector3d(0.1, -0.2, 2.0));
  EXPECT_NEAR(uv.x(), 550.0, 1e-12);  // exact arithmetic up to rounding
  EXPECT_NEAR(uv.y(), 300.0, 1e-12);
  EXPECT_TRUE(std::isnan(intrinsics.ImgFromCam(Eigen::Vector3d(0, 0, -1)).x()));
}

TEST(Intrinsics, DistortionHandWorked) {
  // xn = 0.1, yn = 0.2: r2 = 0.05; k1 = 0.1 -> radial = 1.005;
  // p1 = 0.01: xd += 2 p1 xn yn = 0.0004, yd += p1 (r2 + 2 yn^2) = 0.01 * 0.13 = 0.0013;
  // xd = 0.1005 + 0.0004 = 0.1009, yd = 0.201 + 0.0013 = 0.2023.
  Intrinsics intrinsics;
  intrinsics.width = 100;
  intrinsics.height = 100;
  intrinsics.fx = 1000;
  intrinsics.fy = 1000;
  intrinsics.k1 = 0.1;
  intrinsics.p1 = 0.01;
  const Eigen::Vector2d uv = intrinsics.ImgFromCam(Eigen::Vector3d(0.1, 0.2, 1.0));
  EXPECT_NEAR(uv.x(), 100.9, 1e-10);  // rounding of a few operations on numbers ~100
  EXPECT_NEAR(uv.y(), 202.3, 1e-10);
  // p2 = 0.01 alone: xd = xn + p2 (r2 + 2 xn^2) = 0.1 + 0.01 * 0.07, yd = yn + 2 p2 xn yn.
  intrinsics.k1 = 0;
  intrinsics.p1 = 0;
  intrinsics.p2 = 0.01;
  const Eigen::Vector2d uv2 = intrinsics.ImgFromCam(Eigen::Vector3d(0.1, 0.2, 1.0));
  EXPECT_NEAR(uv2.x(), 100.7, 1e-10);
  EXPECT_NEAR(uv2.y(), 200.4, 1e-10);
}

// Reference values of the full Brown-Conrady model with k2 and k3 non-zero (each alone and all
// together, and a mirrored camera), computed by testdata/distortion_reference.py: the textbook
// formula written out independently in numpy (long double), not by this code.
struct DistortionReference {
  const char* name;
  double params[9];  // fx, fy, cx, cy, k1, k2, k3, p1, p2
  double point[3];   // camera frame
  double u, v;       // expected pixel
};
const DistortionReference kDistortionReference[] = {
    {"all", {1500.5, 1498.25, 640.3, 479.7, -0.21, 0.083, -0.027, 0.0013, -0.00087}, {0.31, -0.22, 1.0}, 1091.402511249351, 160.190556583109},
    {"all", {1500.5, 1498.25, 640.3, 479.7, -0.21, 0.083, -0.027, 0.0013, -0.00087}, {-0.52, 0.41, 1.3}, 68.484434531043, 930.117229628040},
    {"all", {1500.5, 1498.25, 640.3, 479.7, -0.21, 0.083, -0.027, 0.0013, -0.00087}, {0.05, 0.61, 0.9}, 716.357510725034, 1414.465385871047},
    {"all", {1500.5, 1498.25, 640.3, 479.7, -0.21, 0.083, -0.027, 0.0013, -0.00087}, {-0.7, -0.3, 1.1}, -234.822250827304, 106.411392760924},
    {"all", {1500.5, 1498.25, 640.3, 479.7, -0.21, 0.083, -0.027, 0.0013, -0.00087}, {0.0, 0.0, 2.0}, 640.300000000000, 479.700000000000},
    {"k2_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.083, 0.0, 0.0, 0.0}, {0.31, -0.22, 1.0}, 1106.261141873166, 149.513757180889},
    {"k2_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.083, 0.0, 0.0, 0.0}, {-0.52, 0.41, 1.3}, 36.746179077991, 954.865393587425},
    {"k2_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.083, 0.0, 0.0, 0.0}, {0.05, 0.61, 0.9}, 725.140924987226, 1513.207213274079},
    {"k2_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.083, 0.0, 0.0, 0.0}, {-0.7, -0.3, 1.1}, -332.773416135261, 63.293874691868},
    {"k2_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.083, 0.0, 0.0, 0.0}, {0.0, 0.0, 2.0}, 640.300000000000, 479.700000000000},
    {"k3_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.0, -0.027, 0.0, 0.0}, {0.31, -0.22, 1.0}, 1105.417106475685, 150.111851853720},
    {"k3_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.0, -0.027, 0.0, 0.0}, {-0.52, 0.41, 1.3}, 40.383079509561, 952.002137378782},
    {"k3_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.0, -0.027, 0.0, 0.0}, {0.05, 0.61, 0.9}, 723.438485296656, 1492.468593314046},
    {"k3_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.0, -0.027, 0.0, 0.0}, {-0.7, -0.3, 1.1}, -311.724194451621, 72.301442565676},
    {"k3_only", {1500.5, 1498.25, 640.3, 479.7, 0.0, 0.0, -0.027, 0.0, 0.0}, {0.0, 0.0, 2.0}, 640.300000000000, 479.700000000000},
    {"mirrored", {-2200.0, 2201.5, 1023.5, 767.5, 0.05, -0.31, 0.44, -0.0002, 0.0006}, {0.31, -0.22, 1.0}, 339.577192241810, 281.876329175918},
    {"mirrored", {-2200.0, 2201.5, 1023.5, 767.5, 0.05, -0.31, 0.44, -0.0002, 0.0006}, {-0.52, 0.41, 1.3}, 1902.438538063967, 1461.137724575137},
    {"mirrored", {-2200.0, 2201.5, 1023.5, 767.5, 0.05, -0.31, 0.44, -0.0002, 0.0006}, {0.05, 0.61, 0.9}, 900.650435643170, 2259.630264131365},
    {"mirrored", {-2200.0, 2201.5, 1023.5, 767.5, 0.05, -0.31, 0.44, -0.0002, 0.0006}, {-0.7, -0.3, 1.1}, 2423.629855511608, 166.552812172429},
    {"mirrored", {-2200.0, 2201.5, 1023.5, 767.5, 0.05, -0.31, 0.44, -0.0002, 0.0006}, {0.0, 0.0, 2.0}, 1023.500000000000, 767.500000000000},
};

TEST(Intrinsics, DistortionMatchesTextbookReference) {
  for (const DistortionReference& ref : kDistortionReference) {
    Intrinsics k;
    k.width = 2048;
    k.height = 1536;
    k.SetParams(ref.params);
    const Eigen::Vector3d p(ref.point[0], ref.point[1], ref.point[2]);
    const Eigen::Vector2d uv = k.ImgFromCam(p);
    // The table has 12 decimals; double rounding of the formula is ~1e-12 px at |u| ~ 2000.
    EXPECT_NEAR(uv.x(), ref.u, 1e-8) << ref.name << " point " << p.transpose();
    EXPECT_NEAR(uv.y(), ref.v, 1e-8) << ref.name << " point " << p.transpose();
    // The templated form (what Ceres differentiates) gives the same pixel.
    double uv_t[2];
    ImgFromCam(ref.params, ref.point, uv_t);
    EXPECT_NEAR(uv_t[0], ref.u, 1e-8) << ref.name;
    EXPECT_NEAR(uv_t[1], ref.v, 1e-8) << ref.name;
    // And the undistortion takes the reference pixel back to the point's ray (Newton converges
    // to ~1e-16 in normalised units, intrinsics.h; acos resolves ~1e-8 rad, and 1e-7 rad is
    // ~2e-4 px at these focal lengths).
    const Eigen::Vector3d ray = k.CamFromImg(Eigen::Vector2d(ref.u, ref.v));
    EXPECT_LT(std::acos(std::min(1.0, ray.normalized().dot(p.normalized()))), 1e-7)
        << ref.name << " point " << p.transpose();
  }
}

TEST(Intrinsics, ParityHandWorked) {
  // fx = -1000 (mirrored), fy = 1000, cx = 500, cy = 400: the point (0.1, 0.05, 1) lands at
  // u = -1000 * 0.1 + 500 = 400 (left of centre, where the unmirrored camera has 600) and
  // v = 1000 * 0.05 + 400 = 450 (unchanged).
  Intrinsics intrinsics;
  intrinsics.width = 1001;
  intrinsics.height = 801;
  intrinsics.fx = -1000;
  intrinsics.fy = 1000;
  intrinsics.cx = 500;
  intrinsics.cy = 400;
  EXPECT_EQ(intrinsics.Parity(), -1);
  const Eigen::Vector2d uv = intrinsics.ImgFromCam(Eigen::Vector3d(0.1, 0.05, 1.0));
  EXPECT_NEAR(uv.x(), 400.0, 1e-12);  // rounding only
  EXPECT_NEAR(uv.y(), 450.0, 1e-12);
  // The ray back through that pixel is the same direction.
  const Eigen::Vector3d ray = intrinsics.CamFromImg(uv);
  EXPECT_NEAR((ray - Eigen::Vector3d(0.1, 0.05, 1.0).normalized()).norm(), 0.0, 1e-15);
}

TEST(Intrinsics, ParityFxNegativeMirrorsU) {
  // CONVENTIONS.md: a mirrored image is fx < 0. The same point lands mirrored about cx in u,
  // unchanged in v; equivalently the mirrored camera sees (x, y, z) where the normal one sees
  // (-x, y, z).
  for (const Config& config : AllConfigs()) {
    Intrinsics normal = config.intrinsics;
    normal.fx = std::abs(normal.fx);
    normal.p2 = 0;  // p2 couples u with x asymmetrically; the mirror identity holds without it
    Intrinsics mirrored = normal;
    mirrored.fx = -normal.fx;
    EXPECT_EQ(mirrored.Parity(), -1);
    const Eigen::Vector3d point(0.05, -0.03, 1.0);
    const Eigen::Vector2d a = normal.ImgFromCam(point);
    const Eigen::Vector2d b = mirrored.ImgFromCam(point);
    EXPECT_NEAR(b.x() - normal.cx, -(a.x() - normal.cx), 1e-9) << config.name;  // rounding
    EXPECT_NEAR(b.y(), a.y(), 1e-9) << config.name;
    const Eigen::Vector2d c = normal.ImgFromCam(Eigen::Vector3d(-point.x(), point.y(), point.z()));
    EXPECT_NEAR(b.x(), c.x(), 1e-9) << config.name;
    EXPECT_NEAR(b.y(), c.y(), 1e-9) << config.name;
  }
}

TEST(Intrinsics, RoundTripEveryConfiguration) {
  for (const Config& config : AllConfigs()) {
    const Intrinsics& intrinsics = config.intrinsics;
    double worst_px = 0;
    // A 21 x 21 grid over the whole image, corners included.
    for (int i = 0; i <= 20; ++i) {
      for (int j = 0; j <= 20; ++j) {
        const Eigen::Vector2d uv(-0.5 + intrinsics.width * i / 20.0,
                                 -0.5 + intrinsics.height * j / 20.0);
        const Eigen::Vector3d ray = intrinsics.CamFromImg(uv);
        ASSERT_TRUE(ray.allFinite()) << config.name << " at " << uv.transpose();
        EXPECT_NEAR(ray.norm(), 1.0, 1e-15);
        const Eigen::Vector2d back = intrinsics.ImgFromCam(ray);
        worst_px = std::max(worst_px, (back - uv).norm());
      }
    }
    // Requirement: < 1e-9 px. Newton stops at a step <= 1e-14 (normalised), i.e. below
    // 1e-14 * 6e4 = 6e-10 px even for the 400 mm camera, and the error after the last
    // quadratic step is far smaller.
    EXPECT_LT(worst_px, 1e-9) << config.name;
  }
}

TEST(Intrinsics, UnprojectInvertsProjectForRandomDirections) {
  std::mt19937 rng(42);
  for (const Config& config : AllConfigs()) {
    const Intrinsics& intrinsics = config.intrinsics;
    const double half_diagonal = intrinsics.HalfDiagonalFovRad();
    std::uniform_real_distribution<double> radius(0.0, 0.95 * half_diagonal);
    std::uniform_real_distribution<double> angle(0.0, kTwoPi);
    for (int trial = 0; trial < 200; ++trial) {
      const double theta = radius(rng), phi = angle(rng);
      const Eigen::Vector3d dir(
          std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      const Eigen::Vector3d back = intrinsics.CamFromImg(intrinsics.ImgFromCam(dir));
      // 1e-12 rad: pixel rounding (~1e-13 px) over fx >= 900 px is well below this.
      EXPECT_LT(std::atan2(dir.cross(back).norm(), dir.dot(back)), 1e-12) << config.name;
    }
  }
}

// Central finite differences of ImgFromCam over the 9 parameters and the 3 point coordinates.
void NumericJacobian(const Intrinsics& intrinsics,
                     const Eigen::Vector3d& point,
                     Eigen::Matrix<double, 2, 12>* jacobian) {
  const auto params = intrinsics.Params();
  for (int k = 0; k < 12; ++k) {
    double p_plus[L::kNumParams], p_minus[L::kNumParams];
    double x_plus[3], x_minus[3];
    for (int i = 0; i < L::kNumParams; ++i) p_plus[i] = p_minus[i] = params[i];
    for (int i = 0; i < 3; ++i) x_plus[i] = x_minus[i] = point[i];
    double h;
    if (k < L::kNumCoefficients) {
      h = 1e-6 * std::max(1.0, std::abs(params[k]));
      p_plus[k] += h;
      p_minus[k] -= h;
    } else {
      h = 1e-6;
      x_plus[k - L::kNumCoefficients] += h;
      x_minus[k - L::kNumCoefficients] -= h;
    }
    double uv_plus[2], uv_minus[2];
    ImgFromCam(p_plus, x_plus, uv_plus);
    ImgFromCam(p_minus, x_minus, uv_minus);
    for (int r = 0; r < 2; ++r) (*jacobian)(r, k) = (uv_plus[r] - uv_minus[r]) / (2 * h);
  }
}

TEST(Intrinsics, JetJacobianMatchesFiniteDifferences) {
  using Jet = ceres::Jet<double, 12>;
  for (const Config& config : AllConfigs()) {
    const Intrinsics& intrinsics = config.intrinsics;
    const auto params = intrinsics.Params();
    for (const Eigen::Vector2d& uv :
         {Eigen::Vector2d(intrinsics.cx + 3.0, intrinsics.cy - 2.0),
          Eigen::Vector2d(20.0, 30.0),
          Eigen::Vector2d(intrinsics.width - 10.0, intrinsics.height - 40.0)}) {
      const Eigen::Vector3d point = 2.5 * intrinsics.CamFromImg(uv);  // not unit: z matters
      Jet jet_params[L::kNumParams];
      Jet jet_point[3];
      for (int i = 0; i < L::kNumParams; ++i) jet_params[i] = i < L::kNumCoefficients ? Jet(params[i], i) : Jet(params[i]);
      for (int i = 0; i < 3; ++i) jet_point[i] = Jet(point[i], L::kNumCoefficients + i);
      Jet jet_uv[2];
      ImgFromCam(jet_params, jet_point, jet_uv);
      Eigen::Matrix<double, 2, 12> numeric;
      NumericJacobian(intrinsics, point, &numeric);
      for (int r = 0; r < 2; ++r) {
        EXPECT_NEAR(jet_uv[r].a, uv[r], 1e-9) << config.name;
        for (int k = 0; k < 12; ++k) {
          // Central differences with h = 1e-6 (relative): truncation O(h^2) ~ 1e-10 relative,
          // rounding ~ eps * |uv| / h ~ 2e-16 * 5e3 / 1e-6 = 1e-6 absolute.
          EXPECT_NEAR(jet_uv[r].v[k], numeric(r, k), 1e-5 + 1e-7 * std::abs(numeric(r, k)))
              << config.name << " row " << r << " column " << k;
        }
      }
    }
  }
}

TEST(Intrinsics, JetThroughUndistortionMatchesFiniteDifferences) {
  // CamFromImg<Jet> runs Newton on Jets; its derivative must be the implicit-function one.
  using Jet = ceres::Jet<double, 11>;
  for (const Config& config : AllConfigs()) {
    const Intrinsics& intrinsics = config.intrinsics;
    const auto params = intrinsics.Params();
    const double uv[2] = {intrinsics.width * 0.9, intrinsics.height * 0.15};
    Jet jet_params[L::kNumParams];
    Jet jet_uv[2];
    for (int i = 0; i < L::kNumParams; ++i) jet_params[i] = i < L::kNumCoefficients ? Jet(params[i], i) : Jet(params[i]);
    for (int i = 0; i < 2; ++i) jet_uv[i] = Jet(uv[i], L::kNumCoefficients + i);
    Jet ray[3];
    ASSERT_TRUE(CamFromImg(jet_params, jet_uv, ray)) << config.name;
    for (int k = 0; k < 11; ++k) {
      double p_plus[L::kNumParams], p_minus[L::kNumParams];
      double uv_plus[2] = {uv[0], uv[1]}, uv_minus[2] = {uv[0], uv[1]};
      for (int i = 0; i < L::kNumParams; ++i) p_plus[i] = p_minus[i] = params[i];
      double h;
      if (k < L::kNumCoefficients) {
        h = 1e-6 * std::max(1.0, std::abs(params[k]));
        p_plus[k] += h;
        p_minus[k] -= h;
      } else {
        h = 1e-4;
        uv_plus[k - L::kNumCoefficients] += h;
        uv_minus[k - L::kNumCoefficients] -= h;
      }
      double ray_plus[3], ray_minus[3];
      ASSERT_TRUE(CamFromImg(p_plus, uv_plus, ray_plus));
      ASSERT_TRUE(CamFromImg(p_minus, uv_minus, ray_minus));
      for (int r = 0; r < 2; ++r) {
        const double numeric = (ray_plus[r] - ray_minus[r]) / (2 * h);
        // Normalised coordinates are ~1; rounding ~ eps / h ~ 2e-10, truncation ~ h^2.
        EXPECT_NEAR(ray[r].v[k], numeric, 1e-7 + 1e-6 * std::abs(numeric))
            << config.name << " row " << r << " column " << k;
      }
    }
  }
}

TEST(Intrinsics, UndistortionFailsCleanlyOutsideInvertibleRegion) {
  // radial = 1 - 0.5 r2 folds over at r2 = 2/3 (max of r radial at xd ~ 0.544): a distorted
  // radius of 1.0 has no preimage, so Newton must report failure, not a wrong ray.
  Intrinsics intrinsics;
  intrinsics.width = 100;
  intrinsics.height = 100;
  intrinsics.fx = 100;
  intrinsics.fy = 100;
  intrinsics.k1 = -0.5;
  EXPECT_FALSE(intrinsics.CamFromImg(Eigen::Vector2d(100.0, 0.0)).allFinite());
  EXPECT_TRUE(intrinsics.CamFromImg(Eigen::Vector2d(30.0, 0.0)).allFinite());
}

TEST(Intrinsics, IsInImageUsesPixelEdges) {
  const Intrinsics intrinsics = Intrinsics::FromNominal(50, 5, 100, 80);
  EXPECT_TRUE(intrinsics.IsInImage({-0.5, -0.5}));
  EXPECT_TRUE(intrinsics.IsInImage({99.5, 79.5}));
  EXPECT_FALSE(intrinsics.IsInImage({-0.51, 10}));
  EXPECT_FALSE(intrinsics.IsInImage({10, 79.51}));
  EXPECT_FALSE(intrinsics.IsInImage({5, 5}, 6.0));
  EXPECT_TRUE(intrinsics.IsInImage({5.5, 5.5}, 6.0));
}

TEST(Intrinsics, FieldOfViewFromSensorGeometry) {
  // Paper camera at 400 mm: sensor 4608 x 3702 pixels of 6.5 um. Without distortion the half
  // diagonal is atan(half sensor diagonal / focal length) and the full width 2 atan(w/2 / f).
  const Intrinsics intrinsics = Intrinsics::FromNominal(400.0, 6.5, 4608, 3702);
  const double half_diagonal_mm = 0.5 * std::hypot(4608.0, 3702.0) * 6.5e-3;
  EXPECT_NEAR(intrinsics.HalfDiagonalFovRad(), std::atan(half_diagonal_mm / 400.0), 1e-14);
  EXPECT_NEAR(intrinsics.HorizontalFovRad(), 2 * std::atan(2304 * 6.5e-3 / 400.0), 1e-14);
  EXPECT_NEAR(intrinsics.VerticalFovRad(), 2 * std::atan(1851 * 6.5e-3 / 400.0), 1e-14);
  // 6.5 um at 400 mm is 3.352" per pixel.
  EXPECT_NEAR(intrinsics.PixelScaleRad() * kRadToArcsec, 3.3518, 1e-4);
}

TEST(IntrinsicsParamSet, ParseAndPrint) {
  const IntrinsicsParamSet set = IntrinsicsParamSet::Parse("f, pp,k1,k2,p");
  EXPECT_EQ(set.focal, IntrinsicsParamSet::Focal::kSingle);
  EXPECT_TRUE(set.principal_point);
  EXPECT_EQ(set.radial_terms, 2);
  EXPECT_TRUE(set.tangential);
  EXPECT_EQ(set.ToString(), "f,pp,k1,k2,p");
  EXPECT_EQ(IntrinsicsParamSet::Parse(set.ToString()), set);
  EXPECT_EQ(IntrinsicsParamSet::Parse("none").NumFree(), 0);
  EXPECT_EQ(IntrinsicsParamSet::Parse("fxfy").ToString(), "fxfy");
  EXPECT_THROW(IntrinsicsParamSet::Parse("k2"), InputError);      // k2 without k1
  EXPECT_THROW(IntrinsicsParamSet::Parse("f,fxfy"), InputError);  // two focal modes
  EXPECT_THROW(IntrinsicsParamSet::Parse("f,zoom"), InputError);  // unknown token
}

TEST(IntrinsicsParamSet, IndexMap) {
  const IntrinsicsParamSet set = IntrinsicsParamSet::Parse("fxfy,pp,k1,k2,k3,p");
  EXPECT_EQ(set.NumFree(), 9);
  EXPECT_EQ(
      set.FullIndices(),
      (std::vector<int>{L::kFx, L::kFy, L::kCx, L::kCy, L::kK1, L::kK2, L::kK3, L::kP1, L::kP2}));
  const IntrinsicsParamSet single = IntrinsicsParamSet::Parse("f,k1");
  EXPECT_EQ(single.FullIndices(), (std::vector<int>{L::kFx, L::kK1}));
  EXPECT_EQ(single.SlotNames(), (std::vector<std::string>{"f_px", "k1"}));
}

TEST(IntrinsicsParamSet, SingleFocalKeepsParityAndAspect) {
  Intrinsics base = AllConfigs()[6].intrinsics;  // all_mirrored: fx = -900, fy = 905
  ASSERT_LT(base.fx, 0);
  const IntrinsicsParamSet set = IntrinsicsParamSet::Parse("f,pp");
  double reduced[3];
  set.Reduce(base, reduced);
  EXPECT_DOUBLE_EQ(reduced[0], 900.0);  // f = |fx|
  reduced[0] = 1000.0;
  reduced[1] = 500.0;
  const Intrinsics changed = set.Apply(reduced, base);
  EXPECT_DOUBLE_EQ(changed.fx, -1000.0);                 // parity kept
  EXPECT_DOUBLE_EQ(changed.fy, 1000.0 * 905.0 / 900.0);  // aspect kept
  EXPECT_DOUBLE_EQ(changed.cx, 500.0);
  EXPECT_DOUBLE_EQ(changed.k1, base.k1);  // not free: unchanged
  // Reduce then Apply is the identity for every selection.
  for (const char* spec : {"none", "f", "fxfy", "f,pp", "fxfy,pp,k1,k2,k3,p", "k1,p"}) {
    const IntrinsicsParamSet s = IntrinsicsParamSet::Parse(spec);
    std::vector<double> r(s.NumFree());
    s.Reduce(base, r.data());
    EXPECT_EQ(s.Apply(r.data(), base), base) << spec;
  }
}

TEST(Intrinsics, HalfDiagonalOfABarrelLensWhoseCornersFoldIsTheFold) {
  // A 1920 x 1080 meteor camera, f = 1207 px, k1 = -0.2: r_d = r (1 + k1 r^2) peaks at
  // r = 1 / sqrt(-3 k1) = 1.291 (r_d = 0.861), short of the corners' r_d = 0.913, so no ray
  // reaches a corner. The half diagonal is the fold's angle atan(1.291), not 0 (which made
  // every solve of such a frame fail with "radius must be within (0, 90] deg").
  Intrinsics intrinsics = Intrinsics::FromNominal(3.5, 2.9, 1920, 1080);
  intrinsics.k1 = -0.2;
  ASSERT_FALSE(intrinsics.CamFromImg({-0.5, -0.5}).allFinite());
  EXPECT_NEAR(intrinsics.HalfDiagonalFovRad(), std::atan(1.0 / std::sqrt(0.6)), 2e-3);
}

}  // namespace
}  // namespace skyreg
