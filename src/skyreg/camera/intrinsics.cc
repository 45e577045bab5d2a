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

std::string_view ProjectionName(Projection projection) {
  switch (projection) {
    case Projection::kPerspective: return "perspective";
    case Projection::kEquidistant: return "equidistant";
    case Projection::kEquisolid: return "equisolid";
    case Projection::kStereographic: return "stereographic";
    case Projection::kOrthographic: return "orthographic";
  }
  return "perspective";
}

Projection ParseProjection(std::string_view name, std::string_view what) {
  for (int code = 0; code < kNumProjections; ++code) {
    const auto projection = static_cast<Projection>(code);
    if (name == ProjectionName(projection)) return projection;
  }
  SKYREG_REQUIRE(false, what << ": unknown projection \"" << name
                             << "\" (expected perspective, equidistant, equisolid, "
                                "stereographic or orthographic)");
  return Projection::kPerspective;
}

bool IsFisheyeThetaValid(const double* params, double theta_rad) {
  using L = IntrinsicsLayout;
  if (!(theta_rad >= 0 && theta_rad < M_PI)) return false;
  // slope(s) = 1 + a s + b s^2 + c s^3 with s = theta^2; its minimum over [0, s_max] lies at an
  // end or where slope'(s) = a + 2 b s + 3 c s^2 vanishes (written out: two roots at most).
  const double a = 3 * params[L::kK1], b = 5 * params[L::kK2], c = 7 * params[L::kK3];
  const double s_max = theta_rad * theta_rad;
  auto slope = [&](double s) { return 1 + s * (a + s * (b + s * c)); };
  double lowest = std::min(1.0, slope(s_max));
  auto consider = [&](double s) {
    if (s > 0 && s < s_max) lowest = std::min(lowest, slope(s));
  };
  if (c != 0) {
    const double discriminant = 4 * b * b - 12 * a * c;
    if (discriminant >= 0) {
      consider((-2 * b + std::sqrt(discriminant)) / (6 * c));
      consider((-2 * b - std::sqrt(discriminant)) / (6 * c));
    }
  } else if (b != 0) {
    consider(-a / (2 * b));
  }
  if (!(lowest > 0)) return false;
  const auto projection = camera_internal::ProjectionOf(params);
  return camera_internal::FisheyeThetaDistorted(params, theta_rad) <
         camera_internal::FisheyeMaxThetaDistorted(projection);
}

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
  params[L::kProjection] = static_cast<double>(projection);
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
  projection = camera_internal::ProjectionOf(params);
}

void Intrinsics::Check() const {
  SKYREG_REQUIRE(width > 0 && height > 0,
                 "intrinsics: width and height must be positive, got " << width << "x" << height);
  for (double value : Params()) {
    SKYREG_REQUIRE(std::isfinite(value), "intrinsics: parameters must be finite: " << ToString());
  }
  SKYREG_REQUIRE(fx != 0, "intrinsics: fx must be non-zero (its sign is the parity)");
  SKYREG_REQUIRE(fy > 0, "intrinsics: fy must be positive (parity is carried by fx), got " << fy);
  SKYREG_REQUIRE(std::isfinite(image_circle_px) && image_circle_px >= 0,
                 "intrinsics: image_circle_px must be >= 0 (0: no circle), got " << image_circle_px);
  SKYREG_REQUIRE(!IsFisheye(projection) || (p1 == 0 && p2 == 0),
                 "intrinsics: the " << ProjectionName(projection)
                                    << " projection has no tangential terms; p1 and p2 must be 0, got "
                                    << p1 << ", " << p2);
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
  const auto params = Params();
  if (IsFisheye(projection)) {
    if (!IsFisheyeThetaValid(params.data(), AngleFromAxis(point_in_cam))) {
      return Eigen::Vector2d(kNaN, kNaN);
    }
    Eigen::Vector2d uv;
    skyreg::ImgFromCam(params.data(), point_in_cam.data(), uv.data());
    return uv;
  }
  if (!(point_in_cam.z() > 0)) return Eigen::Vector2d(kNaN, kNaN);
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
  const bool in_rectangle = uv.x() >= -0.5 + margin_px && uv.x() <= width - 0.5 - margin_px &&
                            uv.y() >= -0.5 + margin_px && uv.y() <= height - 0.5 - margin_px;
  if (!in_rectangle || image_circle_px <= 0) return in_rectangle;
  return std::hypot(uv.x() - cx, uv.y() - cy) <= image_circle_px - margin_px;
}

double Intrinsics::HalfDiagonalFovRad() const {
  const double u0 = -0.5, u1 = width - 0.5, v0 = -0.5, v1 = height - 0.5;
  double largest = 0;
  const Eigen::Vector2d centre(cx, cy);
  for (const Eigen::Vector2d& corner : {Eigen::Vector2d(u0, v0),
                                        Eigen::Vector2d(u1, v0),
                                        Eigen::Vector2d(u0, v1),
                                        Eigen::Vector2d(u1, v1)}) {
    const Eigen::Vector3d ray = CamFromImg(corner);
    const bool usable = ray.allFinite() && (image_circle_px <= 0 || IsInImage(corner));
    if (usable) {
      largest = std::max(largest, AngleFromAxis(ray));
      continue;
    }
    // A corner outside the image circle or the model's valid region (a fisheye's circle, or a
    // strong barrel k1 whose radial map folds before the corner, as a 3.5 mm meteor lens's
    // does): the last usable point on the way out from the principal point, by bisection (to
    // 1e-6 of the distance). Skipping it made a frame whose four corners fold report 0.
    double inside = 0, outside = 1;
    for (int step = 0; step < 20; ++step) {
      const double mid = 0.5 * (inside + outside);
      const Eigen::Vector2d uv = centre + mid * (corner - centre);
      const bool ok = CamFromImg(uv).allFinite() && (image_circle_px <= 0 ||
                                                     (uv - centre).norm() <= image_circle_px);
      (ok ? inside : outside) = mid;
    }
    largest = std::max(largest, AngleFromAxis(CamFromImg(centre + inside * (corner - centre))));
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
  if (IsFisheye(projection)) os << " projection=" << ProjectionName(projection);
  if (image_circle_px > 0) os << " circle=" << image_circle_px;
  return os.str();
}

}  // namespace skyreg
