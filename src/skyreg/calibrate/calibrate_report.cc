// skyreg/calibrate/calibrate_report.cc: parameter choice, derived numbers, the brief report.
#include "skyreg/calibrate/calibrate_report.h"

#include <cmath>
#include <functional>
#include <sstream>

#include "skyreg/util/units.h"

namespace skyreg {
namespace {

double HalfDiagonalOrPinhole(const Intrinsics& intrinsics) {
  const double theta = intrinsics.HalfDiagonalFovRad();
  if (std::isfinite(theta)) return theta;
  return std::atan(0.5 * std::hypot(intrinsics.width, intrinsics.height) / std::abs(intrinsics.fx));
}

Eigen::Quaterniond ExpLeft(const Eigen::Vector3d& rot, const Eigen::Quaterniond& q) {
  const double angle = rot.norm();
  if (angle == 0) return q;
  return (Eigen::Quaterniond(Eigen::AngleAxisd(angle, rot / angle)) * q).normalized();
}

// Covariance (3x3, rad^2) of three angles g(q) from the camera-frame rotation covariance, by
// central differences of g under q -> exp(rot) q. Angle differences are wrapped into [-pi, pi).
Eigen::Matrix3d PropagateAngles(
    const Eigen::Quaterniond& q,
    const Eigen::Matrix3d& rot_cov,
    const std::function<Eigen::Vector3d(const Eigen::Quaterniond&)>& g) {
  constexpr double kStepRad = 1e-6;  // ~0.2": linear regime, far above rounding (1e-16 rad)
  Eigen::Matrix3d jacobian;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d step = kStepRad * Eigen::Vector3d::Unit(k);
    const Eigen::Vector3d plus = g(ExpLeft(step, q));
    const Eigen::Vector3d minus = g(ExpLeft(-step, q));
    for (int a = 0; a < 3; ++a) jacobian(a, k) = WrapPi(plus[a] - minus[a]) / (2 * kStepRad);
  }
  return jacobian * rot_cov * jacobian.transpose();
}

}  // namespace

IntrinsicsParamSet AutoParamSet(const Intrinsics& intrinsics,
                                int n_stars,
                                std::string* explanation) {
  const double theta_deg = HalfDiagonalOrPinhole(intrinsics) * kRadToDeg;
  IntrinsicsParamSet set;
  set.focal = IntrinsicsParamSet::Focal::kSingle;
  set.principal_point = true;
  const char* field = "narrow";
  if (theta_deg < 5) {
    set.radial_terms = 1;
  } else if (theta_deg < 20) {
    field = "medium";
    set.radial_terms = 2;
    set.tangential = n_stars >= 60;
  } else {
    field = "wide";
    set.radial_terms = n_stars >= 100 ? 3 : 2;
    set.tangential = n_stars >= 60;
  }
  if (n_stars < 15) set.principal_point = false;
  if (n_stars < 10) set.radial_terms = 0;
  if (n_stars < 30) set.radial_terms = std::min(set.radial_terms, 1);
  if (n_stars < 60) set.tangential = false;
  if (IsFisheye(intrinsics.projection)) set.tangential = false;  // the model has no p1, p2
  if (explanation) {
    std::ostringstream os;
    os.precision(3);
    os << "auto: half-diagonal field " << theta_deg << " deg (" << field << "), " << n_stars
       << " stars -> " << set.ToString();
    *explanation = os.str();
  }
  return set;
}

std::string CalibrationSummary::BriefReport() const {
  std::ostringstream os;
  os.precision(4);
  if (!success) {
    os << "not calibrated: " << message << " (" << n_stars << " stars)";
    return os.str();
  }
  os << termination << " after " << iterations << " iterations (" << solves
     << " solves): " << n_used << "/" << n_stars << " stars used, " << n_outliers
     << " outliers, RMS " << rms_residual_px << " px per axis, max " << max_residual_px
     << " px, unit-weight sigma " << unit_weight_sigma << "; solved attitude + "
     << solved.ToString();
  if (principal_point_prior) {
    os << " (cx,cy with prior sigma " << principal_point_prior_sigma_px
       << " px: degenerate with the attitude in narrow fields)";
  }
  os << "; " << param_choice;
  for (const auto& f : fixed) os << "; fixed " << f.name << ": " << f.reason;
  if (covariance_ok) {
    os << "; covariance ok" << (covariance_scaled ? " (scaled by chi2/dof)" : "");
  } else {
    os << "; covariance unavailable: " << covariance_message;
  }
  if (!message.empty()) os << "; " << message;
  return os.str();
}

namespace calibrate_internal {

void FillCamFromIcrs(const CalibrationProblem& problem, CalibrationResult* result) {
  if (problem.directions_in_icrs) {
    result->cam_from_icrs = result->cam_from_enu.normalized();
    result->has_cam_from_icrs = true;
    return;
  }
  if (problem.frame == nullptr) return;
  const Eigen::Vector3d boresight_in_enu =
      result->cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ();
  const AzEl az_el = AzElFromEnu(boresight_in_enu);
  const RaDec boresight = problem.frame->ObservedToIcrs(az_el.az_rad, az_el.el_rad);
  const LocalRotation local = problem.frame->EnuFromIcrsRotationNear(
      boresight.ra_rad, boresight.dec_rad, HalfDiagonalOrPinhole(result->intrinsics));
  result->cam_from_icrs =
      (result->cam_from_enu * Eigen::Quaterniond(local.enu_from_icrs)).normalized();
  result->has_cam_from_icrs = true;
}

void FillUncertainty(const CalibrationProblem& problem,
                     const IntrinsicsParamSet& solved,
                     CalibrationResult* result) {
  using L = IntrinsicsLayout;
  const Intrinsics& k = result->intrinsics;
  const bool have_covariance = result->summary.covariance_ok;
  const Eigen::MatrixXd& c = result->covariance;
  const std::vector<int> free = solved.FullIndices();
  auto slot = [&](const std::string& name) {
    for (size_t i = 0; i < result->covariance_names.size(); ++i) {
      if (result->covariance_names[i] == name) return static_cast<int>(i);
    }
    return -1;
  };
  auto estimate = [&](double value, int full_index, const std::string& name) {
    Estimate e;
    e.value = value;
    e.solved = std::find(free.begin(), free.end(), full_index) != free.end();
    if (!e.solved) {
      e.sigma = 0;
    } else if (have_covariance && slot(name) >= 0) {
      e.sigma = std::sqrt(c(slot(name), slot(name)));
    }
    return e;
  };
  CalibrationUncertainty& u = result->uncertainty;
  u.fx_px = estimate(k.fx, L::kFx, "fx_px");
  u.fy_px = estimate(k.fy, L::kFy, "fy_px");
  if (solved.focal == IntrinsicsParamSet::Focal::kSingle) {  // fy = fx * fy0 / fx0
    u.fy_px.solved = true;
    u.fy_px.sigma = std::abs(k.fy / k.fx) * u.fx_px.sigma;
  }
  u.cx_px = estimate(k.cx, L::kCx, "cx_px");
  u.cy_px = estimate(k.cy, L::kCy, "cy_px");
  u.k1 = estimate(k.k1, L::kK1, "k1");
  u.k2 = estimate(k.k2, L::kK2, "k2");
  u.k3 = estimate(k.k3, L::kK3, "k3");
  u.p1 = estimate(k.p1, L::kP1, "p1");
  u.p2 = estimate(k.p2, L::kP2, "p2");

  auto focal_mm = [&](const Estimate& f_px) {
    Estimate e;
    e.solved = f_px.solved;
    if (problem.pixel_um > 0) {
      e.value = std::abs(f_px.value) * problem.pixel_um / 1000.0;
      e.sigma = f_px.sigma * problem.pixel_um / 1000.0;
    }
    return e;
  };
  u.focal_mm = focal_mm(u.fx_px);
  u.focal_y_mm = focal_mm(u.fy_px);
  auto pixel_scale = [](const Estimate& f_px) {  // atan(1/f), d/df = -1 / (1 + f^2)
    Estimate e;
    e.solved = f_px.solved;
    e.value = std::atan(1.0 / std::abs(f_px.value)) * kRadToArcsec;
    e.sigma = f_px.sigma / (1.0 + f_px.value * f_px.value) * kRadToArcsec;
    return e;
  };
  u.pixel_scale_u_arcsec = pixel_scale(u.fx_px);
  u.pixel_scale_v_arcsec = pixel_scale(u.fy_px);

  Eigen::Matrix3d rot_cov = Eigen::Matrix3d::Constant(std::nan(""));
  if (have_covariance) rot_cov = c.topLeftCorner<3, 3>();
  u.rot_x_sigma_arcsec = std::sqrt(rot_cov(0, 0)) * kRadToArcsec;
  u.rot_y_sigma_arcsec = std::sqrt(rot_cov(1, 1)) * kRadToArcsec;
  u.roll_sigma_arcsec = std::sqrt(rot_cov(2, 2)) * kRadToArcsec;
  u.boresight_sigma_arcsec = std::sqrt(rot_cov(0, 0) + rot_cov(1, 1)) * kRadToArcsec;

  auto angles = [&](const Eigen::Vector3d& value,
                    const Eigen::Matrix3d& cov,
                    Estimate* a,
                    Estimate* b,
                    Estimate* roll) {
    Estimate* out[3] = {a, b, roll};
    for (int i = 0; i < 3; ++i) {
      out[i]->value = value[i];
      out[i]->sigma = std::sqrt(cov(i, i));
      out[i]->solved = true;
    }
  };
  auto mount = [](const Eigen::Quaterniond& q) {
    const MountPointing p = MountFromCamFromEnu(q);
    return Eigen::Vector3d(p.az_rad, p.el_rad, p.roll_rad);
  };
  if (!problem.directions_in_icrs) {
    angles(mount(result->cam_from_enu),
           have_covariance ? PropagateAngles(result->cam_from_enu, rot_cov, mount) : rot_cov,
           &u.az_rad,
           &u.el_rad,
           &u.mount_roll_rad);
  }
  if (result->has_cam_from_icrs) {
    auto equatorial = [](const Eigen::Quaterniond& q) {
      const EquatorialPointing p = EquatorialFromCamFromIcrs(q);
      return Eigen::Vector3d(p.ra_rad, p.dec_rad, p.roll_rad);
    };
    angles(equatorial(result->cam_from_icrs),
           have_covariance ? PropagateAngles(result->cam_from_icrs, rot_cov, equatorial) : rot_cov,
           &u.ra_rad,
           &u.dec_rad,
           &u.equatorial_roll_rad);
  }
}

}  // namespace calibrate_internal
}  // namespace skyreg
