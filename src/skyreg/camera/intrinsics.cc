#include "skyreg/camera/intrinsics.h"

#include <limits>
#include <sstream>

#include "skyreg/util/error.h"

namespace skyreg {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double AngleFromAxis(const Eigen::Vector3d& ray) {
  return std::atan2(ray.head<2>().norm(), ray.z());
}

// Angle between two rays, accurate for small angles too.
double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace

Intrinsics Intrinsics::FromNominal(double focal_mm, double pixel_um, int width, int height) {
  SKYREG_REQUIRE(std::isfinite(focal_mm) && focal_mm > 0,
                 "nominal intrinsics: focal_mm must be positive, got " << focal_mm);
  SKYREG_REQUIRE(std::isfinite(pixel_um) && pixel_um > 0,
                 "nominal intrinsics: pixel_um must be positive, got " << pixel_um);
  SKYREG_REQUIRE(
      width > 0 && height > 0,
      "nominal intrinsics: width and height must be positive, got " << width << "x" << height);
  Intrinsics intrinsics;
  intrinsics.width = width;
  intrinsics.height = height;
  intrinsics.fx = focal_mm / pixel_um * 1000.0;
  intrinsics.fy = intrinsics.fx;
  intrinsics.cx = (width - 1) / 2.0;
  intrinsics.cy = (height - 1) / 2.0;
  return intrinsics;
}

std::array<double, IntrinsicsLayout::kNumParams> Intrinsics::Params() const {
  using L = IntrinsicsLayout;
  std::array<double, L::kNumParams> params{};
  params[L::kFx] = fx;
  params[L::kFy] = fy;
  params[L::kCx] = cx;
  params[L::kCy] = cy;
  params[L::kK1] = k1;
  params[L::kK2] = k2;
  params[L::kK3] = k3;
  params[L::kP1] = p1;
  params[L::kP2] = p2;
  return params;
}

void Intrinsics::SetParams(const double* params) {
  using L = IntrinsicsLayout;
  fx = params[L::kFx];
  fy = params[L::kFy];
  cx = params[L::kCx];
  cy = params[L::kCy];
  k1 = params[L::kK1];
  k2 = params[L::kK2];
  k3 = params[L::kK3];
  p1 = params[L::kP1];
  p2 = params[L::kP2];
}

void Intrinsics::Check() const {
  SKYREG_REQUIRE(width > 0 && height > 0,
                 "intrinsics: width and height must be positive, got " << width << "x" << height);
  for (double value : Params()) {
    SKYREG_REQUIRE(std::isfinite(value), "intrinsics: parameters must be finite: " << ToString());
  }
  SKYREG_REQUIRE(fx != 0, "intrinsics: fx must be non-zero (its sign is the parity)");
  SKYREG_REQUIRE(fy > 0, "intrinsics: fy must be positive (parity is carried by fx), got " << fy);
}

void Intrinsics::CheckPlausible(const std::string& what) const {
  Check();
  SKYREG_REQUIRE(width <= kMaxIntrinsicsSide && height <= kMaxIntrinsicsSide,
                 what << ": image size " << width << " x " << height << " exceeds "
                      << kMaxIntrinsicsSide << " pixels a side");
  SKYREG_REQUIRE(std::abs(fx) >= kMinFocalPx && std::abs(fx) <= kMaxFocalPx && fy >= kMinFocalPx &&
                     fy <= kMaxFocalPx,
                 what << ": focal length fx = " << fx << ", fy = " << fy << " px, expected "
                      << kMinFocalPx << " to " << kMaxFocalPx << " px");
  SKYREG_REQUIRE(cx >= -width && cx <= 2.0 * width,
                 what << ": principal point cx = " << cx << " px is far outside the "
                      << width << "-pixel-wide image (expected " << -width << " to "
                      << 2 * width << ")");
  SKYREG_REQUIRE(cy >= -height && cy <= 2.0 * height,
                 what << ": principal point cy = " << cy << " px is far outside the "
                      << height << "-pixel-high image (expected " << -height << " to "
                      << 2 * height << ")");
  const double coefficients[] = {k1, k2, k3, p1, p2};
  const char* names[] = {"k1", "k2", "k3", "p1", "p2"};
  for (int i = 0; i < 5; ++i) {
    SKYREG_REQUIRE(std::abs(coefficients[i]) <= kMaxDistortion,
                   what << ": distortion " << names[i] << " = " << coefficients[i]
                        << ", expected within +-" << kMaxDistortion);
  }
}

Eigen::Vector2d Intrinsics::ImgFromCam(const Eigen::Vector3d& point_in_cam) const {
  if (!(point_in_cam.z() > 0)) return Eigen::Vector2d(kNaN, kNaN);
  const auto params = Params();
  if (HasDistortion() && !IsDistortionValid(params.data(),
                                            point_in_cam.x() / point_in_cam.z(),
                                            point_in_cam.y() / point_in_cam.z())) {
    return Eigen::Vector2d(kNaN, kNaN);
  }
  Eigen::Vector2d uv;
  skyreg::ImgFromCam(params.data(), point_in_cam.data(), uv.data());
  return uv;
}

Eigen::Vector3d Intrinsics::CamFromImg(const Eigen::Vector2d& uv) const {
  const auto params = Params();
  Eigen::Vector3d ray;
  if (!skyreg::CamFromImg(params.data(), uv.data(), ray.data())) {
    return Eigen::Vector3d(kNaN, kNaN, kNaN);
  }
  return ray.normalized();
}

bool Intrinsics::IsInImage(const Eigen::Vector2d& uv, double margin_px) const {
  return uv.x() >= -0.5 + margin_px && uv.x() <= width - 0.5 - margin_px &&
         uv.y() >= -0.5 + margin_px && uv.y() <= height - 0.5 - margin_px;
}

double Intrinsics::HalfDiagonalFovRad() const {
  const double u0 = -0.5, u1 = width - 0.5, v0 = -0.5, v1 = height - 0.5;
  double largest = 0;
  for (const Eigen::Vector2d& corner : {Eigen::Vector2d(u0, v0),
                                        Eigen::Vector2d(u1, v0),
                                        Eigen::Vector2d(u0, v1),
                                        Eigen::Vector2d(u1, v1)}) {
    largest = std::max(largest, AngleFromAxis(CamFromImg(corner)));
  }
  return largest;
}

double Intrinsics::HorizontalFovRad() const {
  const Eigen::Vector3d left = CamFromImg(Eigen::Vector2d(-0.5, cy));
  const Eigen::Vector3d right = CamFromImg(Eigen::Vector2d(width - 0.5, cy));
  return AngleBetween(left, right);
}

double Intrinsics::VerticalFovRad() const {
  const Eigen::Vector3d top = CamFromImg(Eigen::Vector2d(cx, -0.5));
  const Eigen::Vector3d bottom = CamFromImg(Eigen::Vector2d(cx, height - 0.5));
  return AngleBetween(top, bottom);
}

std::string Intrinsics::ToString() const {
  std::ostringstream os;
  os.precision(10);
  os << width << "x" << height << " fx=" << fx << " fy=" << fy << " cx=" << cx << " cy=" << cy
     << " k=(" << k1 << "," << k2 << "," << k3 << ") p=(" << p1 << "," << p2 << ")";
  return os.str();
}

}  // namespace skyreg
