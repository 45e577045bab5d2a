// skyreg/register/register.cc: solving every view with seeding, the joint problem, and the
// pair analysis (register.h).
#include "skyreg/register/register.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "skyreg/image/image_io.h"
#include "skyreg/register/joint.h"
#include "skyreg/util/error.h"
#include "skyreg/util/threads.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using register_internal::JointCamera;
using register_internal::JointProblem;
using register_internal::JointSolution;
using register_internal::JointStar;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int ReferenceIndex(const Rig& rig, const RegisterOptions& options) {
  if (options.reference_camera.empty()) return 0;
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    if (rig.cameras[c].name == options.reference_camera) return static_cast<int>(c);
  }
  SKYREG_REQUIRE(false,
                 rig.source_name << ": reference camera \"" << options.reference_camera
                                 << "\" is not a camera of the rig");
  return 0;
}

// Rotation vector (axis * angle) of a rotation, radians.
Eigen::Vector3d RotationVector(const Eigen::Quaterniond& q) {
  const Eigen::AngleAxisd aa(q.normalized());
  return aa.axis() * aa.angle();
}

Eigen::Quaterniond ExpLeft(const Eigen::Vector3d& rot, const Eigen::Quaterniond& q) {
  const double angle = rot.norm();
  if (angle == 0) return q;
  return (Eigen::Quaterniond(Eigen::AngleAxisd(angle, rot / angle)) * q).normalized();
}

// d f(exp(rot) * q) / d rot at rot = 0 by central differences (3 x 3).
template <typename F>
Eigen::Matrix3d LeftJacobian(const Eigen::Quaterniond& q, F f) {
  constexpr double kStep = 1e-6;
  Eigen::Matrix3d j;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[k] = kStep;
    j.col(k) = (f(ExpLeft(d, q)) - f(ExpLeft(-d, q))) / (2 * kStep);
  }
  return j;
}

Eigen::Vector3d OffsetDeg(const Eigen::Quaterniond& cam_from_mount) {
  const MountOffset o = MountOffsetFromCamFromMount(cam_from_mount);
  return Eigen::Vector3d(o.pan_rad, o.tilt_rad, o.roll_rad) * kRadToDeg;
}

// The view's solve as a camera model (used when the joint problem does not run).
void UseOwnSolution(RegisteredView* view) {
  view->model.intrinsics = view->solve.intrinsics;
  view->model.cam_from_enu = view->solve.cam_from_enu;
  view->cam_from_icrs = view->solve.cam_from_icrs;
}

}  // namespace

void RegisterOptions::Check() const {
  solve.Check();
  SKYREG_REQUIRE(
      std::isfinite(seeded_pointing_tolerance_deg) && seeded_pointing_tolerance_deg > 0 &&
          seeded_pointing_tolerance_deg <= 30,
      "seeded pointing tolerance must be in (0, 30] deg, got " << seeded_pointing_tolerance_deg);
  SKYREG_REQUIRE(
      principal_point_prior_fraction >= 0 && principal_point_prior_fraction < 1,
      "principal_point_prior_fraction must be in [0, 1), got " << principal_point_prior_fraction);
  SKYREG_REQUIRE(outlier_threshold_sigma > 0, "outlier_threshold_sigma must be > 0");
  SKYREG_REQUIRE(max_rejection_rounds >= 0, "max_rejection_rounds must be >= 0");
  SKYREG_REQUIRE(max_iterations > 0, "max_iterations must be > 0");
  SKYREG_REQUIRE(centroid_sigma_floor_px > 0, "centroid_sigma_floor_px must be > 0");
  SKYREG_REQUIRE(flagged_sigma_factor >= 1, "flagged_sigma_factor must be >= 1");
  SKYREG_REQUIRE(overlap_grid >= 2, "overlap_grid must be >= 2");
  SKYREG_REQUIRE(homography_check_step_px >= 1, "homography_check_step_px must be >= 1");
  SKYREG_REQUIRE(all_pairs_max_cameras >= 0, "all_pairs_max_cameras must be >= 0");
  SKYREG_REQUIRE(overlap_neighbours >= 1 && overlap_neighbours <= 64,
                 "overlap_neighbours must be in [1, 64], got " << overlap_neighbours);
  SKYREG_REQUIRE(joint_dense_max_parameters >= 0, "joint_dense_max_parameters must be >= 0");
  SKYREG_REQUIRE(num_threads >= 0, "num_threads must be >= 0");
}

std::string RegistrationSummary::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(3);
  if (!success) {
    os << "not registered: " << message;
    return os.str();
  }
  os << "registered " << solved << "/" << views << " views, joint rms " << joint_rms_px
     << " px per axis over " << joint_stars << " stars (" << joint_outliers << " outliers)";
  return os.str();
}

const RegisteredView* RegistrationResult::View(int camera_index, int exposure_index) const {
  for (const RegisteredView& v : views) {
    if (v.camera_index == camera_index && v.exposure_index == exposure_index) return &v;
  }
  return nullptr;
}

namespace {

// An image whose size is not the rig camera's would pull the fit (the nominal principal point
// and the field come from the rig's width x height): refuse it.
void RequireRigSize(const Rig& rig,
                    const RigCamera& camera,
                    const Image& image,
                    const std::string& where) {
  if (image.empty()) return;
  SKYREG_REQUIRE(image.width == camera.width && image.height == camera.height,
                 rig.source_name << ": camera \"" << camera.name << "\": image " << where << " is "
                                 << image.width << " x " << image.height
                                 << " px but the rig says width " << camera.width << ", height "
                                 << camera.height);
}

}  // namespace

Image ReadRigImage(const Rig& rig, const RigCamera& camera, const RigExposure& exposure) {
  const std::optional<std::filesystem::path> path = rig.ImagePath(camera, exposure);
  if (!path) return Image();  // the camera skips this exposure (rig-file.md allows it)
  Image image = ReadImage(*path);
  RequireRigSize(rig, camera, image, path->string());
  return image;
}

std::vector<Image> ReadRigImages(const Rig& rig) {
  std::vector<Image> images;
  for (const RigExposure& exposure : rig.exposures) {
    for (const RigCamera& camera : rig.cameras) images.push_back(ReadRigImage(rig, camera, exposure));
  }
  return images;
}

RegistrationResult RegisterImages(const Rig& rig,
                                  const std::vector<Image>& images,
                                  const Catalog& catalog,
                                  const RegisterOptions& options) {
  Stopwatch total;
  options.Check();
  const int n_cam = static_cast<int>(rig.cameras.size());
  const int n_exp = static_cast<int>(rig.exposures.size());
  SKYREG_REQUIRE(static_cast<int>(images.size()) == n_cam * n_exp,
                 rig.source_name << ": " << images.size() << " images given for " << n_cam
                                 << " cameras x " << n_exp << " exposures");
  // Every image against its rig camera before anything is solved.
  for (int e = 0; e < n_exp; ++e) {
    for (int c = 0; c < n_cam; ++c) {
      const Image& image = images[static_cast<size_t>(e) * n_cam + c];
      const auto path = rig.ImagePath(rig.cameras[c], rig.exposures[e]);
      RequireRigSize(rig, rig.cameras[c], image, path ? path->string() : "(in memory)");
    }
  }
  const int ref = ReferenceIndex(rig, options);
  std::vector<RegisteredView> views(static_cast<size_t>(n_cam) * n_exp);
  Stopwatch solve_clock;
  for (int e = 0; e < n_exp; ++e) {
    const RigExposure& exposure = rig.exposures[e];
    auto view_at = [&](int c) -> RegisteredView& {
      return views[static_cast<size_t>(e) * n_cam + c];
    };
    for (int c = 0; c < n_cam; ++c) {
      RegisteredView& v = view_at(c);
      v.camera = rig.cameras[c].name;
      v.exposure = exposure.name;
      v.camera_index = c;
      v.exposure_index = e;
      if (const auto path = rig.ImagePath(rig.cameras[c], exposure)) v.image_path = path->string();
    }
    auto has_image = [&](int c) { return !images[static_cast<size_t>(e) * n_cam + c].empty(); };
    for (int c = 0; c < n_cam; ++c) {
      if (has_image(c)) continue;
      RegisteredView& v = view_at(c);
      v.solve.summary.reason = "no image: the camera skips this exposure";
      v.solved = false;
    }
    auto solve_view = [&](int c, const SolveHints& hints, double tolerance_deg, bool seeded) {
      RegisteredView& v = view_at(c);
      const Image& image = images[static_cast<size_t>(e) * n_cam + c];
      SolveOptions solve_options = options.solve;
      solve_options.pointing_tolerance_deg = tolerance_deg;
      v.solve = SolveImage(image, hints, catalog, solve_options);
      v.seeded = seeded;
      v.pointing_tolerance_deg = tolerance_deg;
      v.solved = v.solve.solved;
    };
    // Seed: the reference camera first, then the others in order until one solves.
    std::vector<int> order = {ref};
    for (int c = 0; c < n_cam; ++c) {
      if (c != ref) order.push_back(c);
    }
    order.erase(std::remove_if(order.begin(), order.end(), [&](int c) { return !has_image(c); }),
                order.end());
    int seed = -1;
    size_t next = 0;
    for (; next < order.size(); ++next) {
      const int c = order[next];
      solve_view(
          c, HintsFromRig(rig, rig.cameras[c], exposure), options.solve.pointing_tolerance_deg, false);
      if (view_at(c).solved) {
        seed = c;
        ++next;
        break;
      }
    }
    std::vector<int> rest(order.begin() + static_cast<long>(next), order.end());
    if (seed < 0 || rest.empty()) continue;
    const Eigen::Quaterniond mount_from_enu =
        (rig.cameras[seed].CamFromMount().conjugate() * view_at(seed).solve.cam_from_enu)
            .normalized();
    auto work = [&](int c) {
      const RigCamera& camera = rig.cameras[c];
      const SolveHints nominal = HintsFromRig(rig, camera, exposure);
      if (options.seed && !camera.pointing) {
        SolveHints seeded = nominal;
        seeded.equatorial.reset();
        seeded.mount = MountFromCamFromEnu((camera.CamFromMount() * mount_from_enu).normalized());
        seeded.pointing_source = "seeded by camera " + rig.cameras[seed].name;
        solve_view(c, seeded, options.seeded_pointing_tolerance_deg, true);
        if (view_at(c).solved) return;
      }
      solve_view(c, nominal, options.solve.pointing_tolerance_deg, false);
    };
    const int threads =
        std::max(1,
                 std::min<int>(static_cast<int>(rest.size()), ClampThreads(options.num_threads)));
    std::atomic<size_t> cursor{0};
    std::vector<std::exception_ptr> errors(threads);
    auto worker = [&](int t) {
      try {
        for (size_t k; (k = cursor.fetch_add(1)) < rest.size();) work(rest[k]);
      } catch (...) {
        errors[t] = std::current_exception();
      }
    };
    RunOnThreads(threads, worker);
    for (const std::exception_ptr& error : errors) {
      if (error) std::rethrow_exception(error);
    }
  }
  const double solve_ms = solve_clock.ElapsedMs();
  RegistrationResult result = RegisterSolved(rig, std::move(views), catalog, options);
  result.timings.solve_ms = solve_ms;
  result.timings.total_ms = total.ElapsedMs();
  return result;
}

RegistrationResult RegisterRig(const Rig& rig,
                               const Catalog& catalog,
                               const RegisterOptions& options) {
  Stopwatch read_clock;
  const std::vector<Image> images = ReadRigImages(rig);
  const double read_ms = read_clock.ElapsedMs();
  RegistrationResult result = RegisterImages(rig, images, catalog, options);
  result.timings.read_ms = read_ms;
  result.timings.total_ms += read_ms;
  return result;
}

namespace {

// The joint problem's exposure of each exposure: itself when one of its views on the mount
// solved (-1 when none did), or with one_mount_attitude the first such exposure for all.
std::vector<int> JointExposures(const Rig& rig,
                                const std::vector<RegisteredView>& views,
                                const RegisterOptions& options) {
  const int n_exp = static_cast<int>(rig.exposures.size());
  std::vector<int> joint_exposure(n_exp, -1);
  for (const RegisteredView& v : views) {
    if (v.solved && !rig.cameras[v.camera_index].pointing) joint_exposure[v.exposure_index] = v.exposure_index;
  }
  if (options.one_mount_attitude) {
    int first = -1;
    for (int& je : joint_exposure) {
      if (je < 0) continue;
      if (first < 0) first = je;
      je = first;
    }
  }
  return joint_exposure;
}

// Fills the joint problem from the solved views.
JointProblem MakeJointProblem(const Rig& rig,
                              const std::vector<RegisteredView>& views,
                              const std::vector<int>& joint_exposure,
                              const std::vector<ObservedFrame>& frames,
                              const Catalog& catalog,
                              int gauge,
                              const std::vector<std::pair<int, int>>& camera_pairs,
                              const RegisterOptions& options) {
  const int n_cam = static_cast<int>(rig.cameras.size());
  const int n_exp = static_cast<int>(rig.exposures.size());
  JointProblem jp;
  jp.cameras.resize(n_cam);
  jp.mount_from_enu.assign(n_exp, Eigen::Quaterniond::Identity());
  jp.exposure_present.assign(n_exp, 0);
  jp.outlier_threshold_sigma = options.outlier_threshold_sigma;
  jp.min_outlier_residual_px = options.min_outlier_residual_px;
  jp.max_rejection_rounds = options.max_rejection_rounds;
  jp.max_iterations = options.max_iterations;
  jp.num_threads = std::max(1, options.num_threads);
  jp.covariance_pairs = camera_pairs;
  jp.dense_max_parameters = options.joint_dense_max_parameters;
  // Mount attitude per exposure: from the gauge camera when it solved, else any solved one.
  // One shared attitude (one_mount_attitude): only the first such exposure's is a parameter.
  for (int e = 0; e < n_exp; ++e) {
    if (joint_exposure[e] != e) continue;
    int from = -1;
    for (const RegisteredView& v : views) {
      if (v.exposure_index != e || !v.solved || rig.cameras[v.camera_index].pointing) continue;
      if (from < 0 || v.camera_index == gauge) from = v.camera_index;
    }
    if (from < 0) continue;
    jp.exposure_present[e] = 1;
    for (const RegisteredView& v : views) {
      if (v.exposure_index == e && v.camera_index == from) {
        jp.mount_from_enu[e] =
            (rig.cameras[from].CamFromMount().conjugate() * v.solve.cam_from_enu).normalized();
      }
    }
  }
  for (size_t k = 0; k < views.size(); ++k) {
    const RegisteredView& v = views[k];
    if (!v.solved || joint_exposure[v.exposure_index] < 0) continue;
    const RigCamera& rig_camera = rig.cameras[v.camera_index];
    // A camera with its own pointing is not on the mount: one cam_from_mount for it holds only
    // within a single exposure.
    if (rig_camera.pointing && rig.exposures.size() > 1) continue;
    JointCamera& camera = jp.cameras[v.camera_index];
    if (!camera.present) {
      camera.present = true;
      camera.gauge = v.camera_index == gauge;
      camera.initial = v.solve.intrinsics;
      if (v.solve.calibrated) {
        camera.params = v.solve.calibration.summary.solved;
      } else {
        camera.params = IntrinsicsParamSet::Parse("f");
      }
      camera.cam_from_mount =
          camera.gauge
              ? rig_camera.CamFromMount()
              : (v.solve.cam_from_enu * jp.mount_from_enu[joint_exposure[v.exposure_index]].conjugate())
                    .normalized();
      const Intrinsics nominal = rig_camera.NominalIntrinsics();
      camera.prior_centre_px = Eigen::Vector2d(nominal.cx, nominal.cy);
      camera.prior_sigma_px =
          rig_camera.principal_point_sigma_px
              ? *rig_camera.principal_point_sigma_px
              : options.principal_point_prior_fraction * std::hypot(nominal.width, nominal.height);
    }
    const ObservedFrame& frame = frames[v.exposure_index];
    for (size_t s = 0; s < v.solve.stars.size(); ++s) {
      const SolvedStar& star = v.solve.stars[s];
      if (star.outlier) continue;
      JointStar js;
      js.view = static_cast<int>(k);
      js.camera = v.camera_index;
      js.exposure = joint_exposure[v.exposure_index];
      js.solved_star = static_cast<int>(s);
      js.dir_in_enu = frame.ObservedDirInEnu(catalog[star.catalog_index]);
      js.uv_px = star.measured_uv_px;
      if (options.weight_by_centroid_sigma && star.detection_index >= 0 &&
          star.detection_index < static_cast<int>(v.solve.detection.stars.size())) {
        const DetectedStar& d = v.solve.detection.stars[star.detection_index];
        js.sigma_px = std::hypot(d.position_sigma_px, options.centroid_sigma_floor_px);
        constexpr uint32_t kFlagged =
            kDetectSaturated | kDetectBlended | kDetectEdge | kDetectFitFailed;
        if ((d.flags & kFlagged) != 0) js.sigma_px *= options.flagged_sigma_factor;
        if (!(js.sigma_px > 0) || !std::isfinite(js.sigma_px)) js.sigma_px = 1.0;
      }
      jp.stars.push_back(js);
    }
  }
  return jp;
}

// Fills cameras[] and exposures[] and the views' models from the joint solution.
void ApplyJointSolution(const Rig& rig,
                        const std::vector<int>& joint_exposure,
                        const JointProblem& jp,
                        const JointSolution& js,
                        const std::vector<ObservedFrame>& frames,
                        RegistrationResult* result) {
  const int n_cam = static_cast<int>(rig.cameras.size());
  for (int c = 0; c < n_cam; ++c) {
    RegisteredCamera& cam = result->cameras[c];
    if (!jp.cameras[c].present) continue;
    cam.registered = true;
    cam.gauge = jp.cameras[c].gauge;
    cam.intrinsics = js.intrinsics[c];
    cam.solved_params = jp.cameras[c].params.ToString();
    cam.cam_from_mount = js.cam_from_mount[c];
    cam.cam_from_mount_covariance = js.camera_rotation_covariance[c];
    // Intrinsics estimates: value from the solution, sigma from the slot covariance.
    const double pixel_um = rig.cameras[c].pixel_um;
    const Intrinsics& k = cam.intrinsics;
    // Held at its value (sigma 0) until the slot loop frees it.
    auto set = [](Estimate* e, double value) { *e = Estimate{value, 0.0, false}; };
    auto set_free = [](Estimate* e, double sigma) {
      e->sigma = sigma;
      e->solved = true;
    };
    set(&cam.fx_px, k.fx), set(&cam.fy_px, k.fy), set(&cam.cx_px, k.cx), set(&cam.cy_px, k.cy);
    set(&cam.k1, k.k1), set(&cam.k2, k.k2), set(&cam.k3, k.k3), set(&cam.p1, k.p1),
        set(&cam.p2, k.p2);
    set(&cam.focal_mm, std::abs(k.fx) * pixel_um / 1000.0);
    cam.intrinsics_slots = js.slot_names[c];
    cam.intrinsics_covariance = js.slot_covariance[c];
    const std::vector<std::string>& names = js.slot_names[c];
    for (size_t s = 0; s < names.size(); ++s) {
      const double sigma = std::sqrt(js.slot_covariance[c](s, s));
      const std::string& n = names[s];
      if (n == "f_px") {
        set_free(&cam.fx_px, sigma);
        set_free(&cam.fy_px, sigma * k.fy / std::abs(k.fx));
        set_free(&cam.focal_mm, sigma * pixel_um / 1000.0);
      } else if (n == "fx_px") {
        set_free(&cam.fx_px, sigma);
        set_free(&cam.focal_mm, sigma * pixel_um / 1000.0);
      } else if (n == "fy_px") {
        set_free(&cam.fy_px, sigma);
      } else if (n == "cx_px") {
        set_free(&cam.cx_px, sigma);
      } else if (n == "cy_px") {
        set_free(&cam.cy_px, sigma);
      } else if (n == "k1") {
        set_free(&cam.k1, sigma);
      } else if (n == "k2") {
        set_free(&cam.k2, sigma);
      } else if (n == "k3") {
        set_free(&cam.k3, sigma);
      } else if (n == "p1") {
        set_free(&cam.p1, sigma);
      } else if (n == "p2") {
        set_free(&cam.p2, sigma);
      }
    }
    // Mounting offset with sigma by first-order propagation.
    const Eigen::Vector3d offset = OffsetDeg(cam.cam_from_mount);
    const Eigen::Matrix3d j = LeftJacobian(cam.cam_from_mount, OffsetDeg);
    const Eigen::Matrix3d cov = j * cam.cam_from_mount_covariance * j.transpose();
    cam.pan_deg = Estimate{offset[0], std::sqrt(cov(0, 0)), !cam.gauge};
    cam.tilt_deg = Estimate{offset[1], std::sqrt(cov(1, 1)), !cam.gauge};
    cam.roll_deg = Estimate{offset[2], std::sqrt(cov(2, 2)), !cam.gauge};
  }
  for (size_t e = 0; e < rig.exposures.size(); ++e) {
    RegisteredExposure& ex = result->exposures[e];
    const int je = joint_exposure[e];
    if (je < 0 || !jp.exposure_present[je]) continue;
    ex.registered = true;
    ex.mount_from_enu = js.mount_from_enu[je];
    ex.mount_from_enu_covariance = js.mount_covariance[je];
    ex.solved_mount = MountFromCamFromEnu(ex.mount_from_enu);
    const std::optional<RigPointing>& reported = rig.exposures[e].mount;
    if (reported && reported->IsHorizontal()) {
      ex.has_reported = true;
      ex.reported_mount = reported->ToMount();
      ex.az_error_raw_arcsec =
          WrapPi(ex.solved_mount.az_rad - ex.reported_mount.az_rad) * kRadToArcsec;
      ex.az_error_arcsec = ex.az_error_raw_arcsec * std::cos(ex.solved_mount.el_rad);
      ex.el_error_arcsec = (ex.solved_mount.el_rad - ex.reported_mount.el_rad) * kRadToArcsec;
      ex.roll_error_arcsec =
          WrapPi(ex.solved_mount.roll_rad - ex.reported_mount.roll_rad) * kRadToArcsec;
      ex.total_error_arcsec =
          RotationAngleBetween(ex.mount_from_enu, CamFromEnuFromMount(ex.reported_mount)) *
          kRadToArcsec;
    }
  }
  for (size_t k = 0; k < result->views.size(); ++k) {
    RegisteredView& v = result->views[k];
    const int je = joint_exposure[v.exposure_index];
    if (!v.solved || je < 0 || !jp.exposure_present[je] || !jp.cameras[v.camera_index].present)
      continue;
    const int c = v.camera_index;
    v.model.intrinsics = js.intrinsics[c];
    v.model.cam_from_enu = (js.cam_from_mount[c] * js.mount_from_enu[je]).normalized();
    const ObservedFrame& frame = frames[v.exposure_index];
    const Eigen::Vector3d axis = v.model.cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ();
    const AzEl az_el = AzElFromEnu(axis);
    const RaDec ra_dec = frame.ObservedToIcrs(az_el.az_rad, az_el.el_rad);
    const LocalRotation local = frame.EnuFromIcrsRotationNear(
        ra_dec.ra_rad, ra_dec.dec_rad, v.model.intrinsics.HalfDiagonalFovRad());
    v.cam_from_icrs = (v.model.cam_from_enu * Eigen::Quaterniond(local.enu_from_icrs)).normalized();
  }
}

// The (view_i, view_j) pairs to analyse, i < j in rig order within one exposure (see
// RegisterOptions::pairs). The overlap test compares boresights of the views' current models:
// O(n^2) dot products, a few milliseconds for 500 cameras; the expensive pair analysis runs
// only on the pairs kept, at most n (overlap_neighbours + 1) of them.
std::vector<std::pair<size_t, size_t>> SelectPairs(const std::vector<RegisteredView>& views,
                                                   int n_cam,
                                                   int n_exp,
                                                   int reference_camera,
                                                   const RegisterOptions& options) {
  const bool all = options.pairs == RegisterOptions::PairSelection::kAll ||
                   (options.pairs == RegisterOptions::PairSelection::kAuto &&
                    n_cam <= options.all_pairs_max_cameras);
  std::vector<std::pair<size_t, size_t>> pairs;
  for (int e = 0; e < n_exp; ++e) {
    auto view = [&](int c) { return static_cast<size_t>(e) * n_cam + c; };
    auto solved = [&](int c) { return view(c) < views.size() && views[view(c)].solved; };
    if (all) {
      for (int i = 0; i < n_cam; ++i) {
        for (int j = i + 1; j < n_cam; ++j) {
          if (solved(i) && solved(j)) pairs.emplace_back(view(i), view(j));
        }
      }
      continue;
    }
    std::vector<Eigen::Vector3d> axis(n_cam, Eigen::Vector3d::Zero());
    std::vector<double> half_fov(n_cam, 0);
    for (int c = 0; c < n_cam; ++c) {
      if (!solved(c)) continue;
      axis[c] = views[view(c)].model.cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ();
      half_fov[c] = views[view(c)].model.intrinsics.HalfDiagonalFovRad();
    }
    auto separation = [&](int i, int j) {
      return std::atan2(axis[i].cross(axis[j]).norm(), axis[i].dot(axis[j]));
    };
    auto overlaps = [&](int i, int j) { return separation(i, j) < half_fov[i] + half_fov[j]; };
    std::set<std::pair<int, int>> chosen;
    auto choose = [&](int i, int j) { chosen.insert({std::min(i, j), std::max(i, j)}); };
    std::vector<std::pair<double, int>> near;
    for (int i = 0; i < n_cam; ++i) {
      if (!solved(i)) continue;
      if (reference_camera >= 0 && reference_camera != i && solved(reference_camera) &&
          overlaps(i, reference_camera)) {
        choose(i, reference_camera);
      }
      near.clear();
      for (int j = 0; j < n_cam; ++j) {
        if (j != i && solved(j) && overlaps(i, j)) near.emplace_back(separation(i, j), j);
      }
      const size_t k = std::min(near.size(), static_cast<size_t>(options.overlap_neighbours));
      std::partial_sort(near.begin(), near.begin() + k, near.end());
      for (size_t n = 0; n < k; ++n) choose(i, near[n].second);
    }
    for (const auto& [i, j] : chosen) pairs.emplace_back(view(i), view(j));
  }
  return pairs;
}

}  // namespace

RegistrationResult RegisterSolved(const Rig& rig,
                                  std::vector<RegisteredView> views,
                                  const Catalog& catalog,
                                  const RegisterOptions& options) {
  Stopwatch total;
  options.Check();
  RegistrationResult result;
  result.views = std::move(views);
  const int n_cam = static_cast<int>(rig.cameras.size());
  const int n_exp = static_cast<int>(rig.exposures.size());
  result.reference_camera = ReferenceIndex(rig, options);
  result.cameras.resize(n_cam);
  result.exposures.resize(n_exp);
  for (int c = 0; c < n_cam; ++c) {
    result.cameras[c].name = rig.cameras[c].name;
    const MountOffset nominal = rig.cameras[c].Offset();
    result.cameras[c].nominal_offset_deg = {
        nominal.pan_rad * kRadToDeg, nominal.tilt_rad * kRadToDeg, nominal.roll_rad * kRadToDeg};
  }
  for (int e = 0; e < n_exp; ++e) result.exposures[e].name = rig.exposures[e].name;
  std::vector<ObservedFrame> frames;
  for (const RigExposure& exposure : rig.exposures) {
    frames.emplace_back(SiteOf(rig), UtcOf(exposure), WeatherOf(rig), EarthOrientationOf(rig));
  }
  RegistrationSummary& summary = result.summary;
  summary.views = static_cast<int>(result.views.size());
  for (RegisteredView& v : result.views) {
    v.solved = v.solve.solved;
    if (v.solved) {
      ++summary.solved;
      UseOwnSolution(&v);
    }
  }
  if (summary.solved == 0) {
    summary.message = "no view solved";
    for (const RegisteredView& v : result.views) {
      summary.message += "; " + v.camera + (v.exposure.empty() ? "" : "/" + v.exposure) + ": " +
                         v.solve.summary.reason;
    }
    result.timings.total_ms = total.ElapsedMs();
    return result;
  }
  // Gauge: the reference camera if it solved anywhere, else the first camera that did.
  int gauge = -1;
  for (const RegisteredView& v : result.views) {
    if (!v.solved || rig.cameras[v.camera_index].pointing) continue;
    if (gauge < 0 || v.camera_index == result.reference_camera) gauge = v.camera_index;
  }
  std::vector<std::vector<char>> inlier(result.views.size());
  for (size_t k = 0; k < result.views.size(); ++k) {
    for (const SolvedStar& s : result.views[k].solve.stars) inlier[k].push_back(!s.outlier);
  }
  // Pairs to analyse, chosen on the views' own solutions; their camera pairs are the only
  // cross-covariances the joint fit computes.
  const std::vector<std::pair<size_t, size_t>> view_pairs =
      SelectPairs(result.views, n_cam, n_exp, result.reference_camera, options);
  std::vector<std::pair<int, int>> camera_pairs;
  for (const auto& [ki, kj] : view_pairs) {
    camera_pairs.emplace_back(result.views[ki].camera_index, result.views[kj].camera_index);
  }
  std::sort(camera_pairs.begin(), camera_pairs.end());
  camera_pairs.erase(std::unique(camera_pairs.begin(), camera_pairs.end()), camera_pairs.end());
  std::map<std::pair<int, int>, Eigen::Matrix3d> cross_covariance;
  Stopwatch joint_clock;
  if (options.joint && gauge >= 0) {
    const std::vector<int> joint_exposure = JointExposures(rig, result.views, options);
    const JointProblem jp = MakeJointProblem(
        rig, result.views, joint_exposure, frames, catalog, gauge, camera_pairs, options);
    const JointSolution js = register_internal::SolveJoint(jp);
    summary.joint_termination = js.termination;
    if (js.success) {
      ApplyJointSolution(rig, joint_exposure, jp, js, frames, &result);
      summary.joint_stars = js.n_inliers;
      summary.joint_outliers = static_cast<int>(jp.stars.size()) - js.n_inliers;
      summary.joint_rms_px = js.rms_px;
      summary.joint_unit_weight_sigma = js.unit_weight_sigma;
      summary.covariance_ok = js.covariance_ok;
      summary.covariance_message = js.covariance_message;
      for (size_t p = 0; p < jp.covariance_pairs.size(); ++p) {
        cross_covariance[jp.covariance_pairs[p]] = js.pair_rotation_covariance[p];
      }
      std::vector<double> sum_sq(result.views.size(), 0.0);
      for (size_t s = 0; s < jp.stars.size(); ++s) {
        const int k = jp.stars[s].view;
        if (!js.inlier[s]) {
          inlier[k][jp.stars[s].solved_star] = 0;
          continue;
        }
        ++result.views[k].joint_stars;
        sum_sq[k] += js.residual_px[s].squaredNorm();
      }
      for (size_t k = 0; k < result.views.size(); ++k) {
        const int n = result.views[k].joint_stars;
        result.views[k].joint_rms_px = n > 0 ? std::sqrt(sum_sq[k] / (2.0 * n)) : 0.0;
      }
    } else {
      summary.message = "joint problem failed (" + js.message + "); views keep their own solutions";
    }
  }
  result.timings.joint_ms = joint_clock.ElapsedMs();

  // Pairs.
  Stopwatch pairs_clock;
  {
    {
      for (const auto& [ki, kj] : view_pairs) {
        const RegisteredView& vi = result.views[ki];
        const RegisteredView& vj = result.views[kj];
        const int i = vi.camera_index, j = vj.camera_index;
        CameraPair pair;
        pair.view_i = static_cast<int>(ki);
        pair.view_j = static_cast<int>(kj);
        pair.camera_i = vi.camera;
        pair.camera_j = vj.camera;
        pair.exposure = vi.exposure;
        pair.cam_i_from_cam_j =
            (vi.model.cam_from_enu * vj.model.cam_from_enu.conjugate()).normalized();
        const Eigen::Matrix3d r_ij = pair.cam_i_from_cam_j.toRotationMatrix();
        pair.rotation_arcsec = RotationVector(pair.cam_i_from_cam_j) * kRadToArcsec;
        pair.rotation_angle_deg = pair.rotation_arcsec.norm() / 3600.0;
        pair.image_i_from_image_j =
            (ImageFrameFromEnu(vi.model) * ImageFrameFromEnu(vj.model).conjugate()).normalized();
        pair.image_rotation_arcsec = RotationVector(pair.image_i_from_image_j) * kRadToArcsec;
        // Covariance of the error rotation delta (camera-i frame): delta = a_i - R_ij a_j.
        Eigen::Matrix3d cov = Eigen::Matrix3d::Constant(kNaN);
        const bool joint_ok = result.cameras[i].registered && result.cameras[j].registered;
        if (joint_ok && summary.covariance_ok) {
          // From the joint covariance: delta = a_i - R_ij a_j, a_c the rotation vector of
          // cam_from_mount_c (camera frame).
          const Eigen::Matrix3d& sii = result.cameras[i].cam_from_mount_covariance;
          const Eigen::Matrix3d& sjj = result.cameras[j].cam_from_mount_covariance;
          const auto found = cross_covariance.find({i, j});
          const Eigen::Matrix3d sij =
              found != cross_covariance.end() ? found->second : Eigen::Matrix3d::Constant(kNaN);
          cov =
              sii + r_ij * sjj * r_ij.transpose() - sij * r_ij.transpose() - r_ij * sij.transpose();
        } else if (vi.solve.calibrated && vj.solve.calibrated &&
                   vi.solve.calibration.summary.covariance_ok &&
                   vj.solve.calibration.summary.covariance_ok) {
          const Eigen::Matrix3d ci = vi.solve.calibration.covariance.topLeftCorner<3, 3>();
          const Eigen::Matrix3d cj = vj.solve.calibration.covariance.topLeftCorner<3, 3>();
          cov = ci + r_ij * cj * r_ij.transpose();  // independent solves
        }
        const Eigen::Matrix3d jr = LeftJacobian(
            pair.cam_i_from_cam_j, [](const Eigen::Quaterniond& q) { return RotationVector(q); });
        const Eigen::Matrix3d rot_cov = jr * cov * jr.transpose();
        for (int a = 0; a < 3; ++a)
          pair.rotation_sigma_arcsec[a] = std::sqrt(rot_cov(a, a)) * kRadToArcsec;
        pair.homography_i_from_j = InfiniteHomography(vi.model, vj.model);
        pair.has_distortion =
            vi.model.intrinsics.HasDistortion() || vj.model.intrinsics.HasDistortion();
        const Intrinsics& kj_in = vj.model.intrinsics;
        const int step = options.homography_check_step_px;
        for (int v = 0; v < kj_in.height; v += step) {
          for (int u = 0; u < kj_in.width; u += step) {
            const Eigen::Vector2d full = MapPixel(vi.model, vj.model, Eigen::Vector2d(u, v));
            if (!full.allFinite() || !vi.model.intrinsics.IsInImage(full)) continue;
            const Eigen::Vector2d hom =
                ApplyHomography(pair.homography_i_from_j, Eigen::Vector2d(u, v));
            pair.homography_max_error_px =
                std::max(pair.homography_max_error_px, (hom - full).norm());
          }
        }
        // Common stars (inliers of both views), matched by catalogue index.
        std::map<uint32_t, size_t> in_i;
        for (size_t s = 0; s < vi.solve.stars.size(); ++s) {
          if (inlier[ki][s]) in_i[vi.solve.stars[s].catalog_index] = s;
        }
        double sum_sq = 0;
        for (size_t s = 0; s < vj.solve.stars.size(); ++s) {
          if (!inlier[kj][s]) continue;
          const auto it = in_i.find(vj.solve.stars[s].catalog_index);
          if (it == in_i.end()) continue;
          PairStar ps;
          ps.id = vj.solve.stars[s].id;
          ps.uv_i_px = vi.solve.stars[it->second].measured_uv_px;
          ps.uv_j_px = vj.solve.stars[s].measured_uv_px;
          ps.mapped_i_px = MapPixel(vi.model, vj.model, ps.uv_j_px);
          if (!ps.mapped_i_px.allFinite()) continue;
          ps.residual_px = ps.mapped_i_px - ps.uv_i_px;
          sum_sq += ps.residual_px.squaredNorm();
          pair.max_px = std::max(pair.max_px, ps.residual_px.norm());
          pair.stars.push_back(ps);
        }
        if (!pair.stars.empty()) {
          pair.rms_norm_px = std::sqrt(sum_sq / pair.stars.size());
          pair.rms_px = pair.rms_norm_px / std::sqrt(2.0);
        }
        pair.overlap = ComputeFieldOverlap(vi.model, vj.model, options.overlap_grid);
        result.pairs.push_back(std::move(pair));
      }
    }
  }
  result.timings.pairs_ms = pairs_clock.ElapsedMs();
  summary.success = true;
  if (summary.message.empty()) summary.message = "registered";
  result.timings.total_ms = total.ElapsedMs();
  return result;
}

}  // namespace skyreg
