#include "skyreg/simulate/simulate_rig.h"

#include <algorithm>

#include <optional>
#include <cmath>
#include <cstdio>
#include <map>

#include "skyreg/camera/pointing.h"
#include "skyreg/simulate/random.h"
#include "skyreg/sky/observed.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::simulate {
namespace {

using nlohmann::json;

json QuaternionJson(const Eigen::Quaterniond& q) {
  const Eigen::Quaterniond n = q.normalized();
  return json{{"w", n.w()}, {"x", n.x()}, {"y", n.y()}, {"z", n.z()}};
}

json PointingJson(const RigPointing& p) {
  if (p.IsHorizontal()) return json{{"az_deg", p.az_deg}, {"el_deg", p.el_deg}, {"roll_deg", p.roll_deg}};
  return json{{"ra_deg", p.ra_deg}, {"dec_deg", p.dec_deg}, {"roll_deg", p.roll_deg}};
}

// One draw of the error model: bias + truncated Gaussian per axis.
std::array<double, 3> DrawError(const MountErrorModel& model, uint64_t seed) {
  RandomSampler r(seed);
  std::array<double, 3> error{};
  for (int i = 0; i < 3; ++i) {
    double x = 0;
    if (model.sigma_deg[i] > 0) {
      do {
        x = model.sigma_deg[i] * r.Normal();
      } while (model.max_abs_deg > 0 && std::abs(x) > model.max_abs_deg);
    }
    error[i] = model.bias_deg[i] + x;
  }
  return error;
}

RigPointing AddError(const RigPointing& p, const std::array<double, 3>& error_deg) {
  RigPointing out = p;
  if (p.IsHorizontal()) {
    out.az_deg = std::fmod(p.az_deg + error_deg[0] + 360.0, 360.0);
    out.el_deg = std::clamp(p.el_deg + error_deg[1], -90.0, 90.0);
  } else {
    out.ra_deg = std::fmod(p.ra_deg + error_deg[0] + 360.0, 360.0);
    out.dec_deg = std::clamp(p.dec_deg + error_deg[1], -90.0, 90.0);
  }
  out.roll_deg = p.roll_deg + error_deg[2];
  return out;
}

// Rotation from ENU to ICRS near a direction (aberration and refraction absorbed locally).
Eigen::Matrix3d EnuFromIcrsAt(const ObservedFrame& frame, double ra_rad, double dec_rad, double radius_rad) {
  // A fisheye's half diagonal may pass 90 deg; the best rotation is then fitted over 90 deg.
  return frame.EnuFromIcrsRotationNear(ra_rad, dec_rad, std::clamp(radius_rad, 1e-3, kPi / 2))
      .enu_from_icrs;
}

// cam_from_enu of a pointing (horizontal: direct; equatorial: through the local rotation).
Eigen::Quaterniond CamFromEnuOf(const RigPointing& p, const ObservedFrame& frame, double radius_rad) {
  if (p.IsHorizontal()) return CamFromEnuFromMount(p.ToMount());
  const EquatorialPointing eq = p.ToEquatorial();
  const Eigen::Matrix3d enu_from_icrs = EnuFromIcrsAt(frame, eq.ra_rad, eq.dec_rad, radius_rad);
  return Eigen::Quaterniond(CamFromIcrsFromEquatorial(eq).toRotationMatrix() * enu_from_icrs.transpose());
}

// The boresight of a cam_from_enu as observed az/el and astrometric ICRS ra/dec.
struct Boresight {
  AzEl az_el;
  RaDec icrs;
};
Boresight BoresightOf(const Eigen::Quaterniond& cam_from_enu, const ObservedFrame& frame) {
  Boresight b;
  b.az_el = AzElFromEnu(cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ());
  b.icrs = frame.ObservedToIcrs(b.az_el.az_rad, b.az_el.el_rad);
  return b;
}

struct TrueCamera {
  Intrinsics intrinsics;
  double focal_mm = 0;
  MountOffset offset;
  Eigen::Quaterniond cam_from_mount = Eigen::Quaterniond::Identity();
  ImageModel model;
};

// The pixels no light reaches (Render's dark_mask): outside the image circle or the model's
// valid region (a fisheye), and with the ground, those whose ray points below elevation 0 or
// below the landscape's horizon profile (config.horizon: trees and buildings).
// Empty when every pixel is lit (a perspective camera without ground, as before fisheyes).
std::vector<uint8_t> DarkMask(const Intrinsics& k, const Eigen::Quaterniond& cam_from_enu,
                              const SimulationConfig& config) {
  const bool ground = config.ground;
  const bool circle = k.image_circle_px > 0;
  if (!circle && !IsFisheye(k.projection) && !ground) return {};
  const Eigen::Matrix3d enu_from_cam = cam_from_enu.conjugate().toRotationMatrix();
  std::vector<uint8_t> dark(static_cast<size_t>(k.width) * k.height, 0);
  bool any = false;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector2d uv(u, v);
      bool unlit = circle && !k.IsInImage(uv);
      if (!unlit && (IsFisheye(k.projection) || ground)) {
        const Eigen::Vector3d ray = k.CamFromImg(uv);
        unlit = !ray.allFinite();
        if (!unlit && ground) {
          const Eigen::Vector3d enu = (enu_from_cam * ray).normalized();
          const double el_deg = std::asin(std::clamp(enu.z(), -1.0, 1.0)) * kRadToDeg;
          const double horizon_deg =
              config.horizon.empty() ? 0.0 : config.HorizonElevationDeg(std::atan2(enu.x(), enu.y()) * kRadToDeg);
          unlit = el_deg < std::max(0.0, horizon_deg);
        }
      }
      dark[static_cast<size_t>(v) * k.width + u] = unlit;
      any = any || unlit;
    }
  }
  if (!any) dark.clear();
  return dark;
}

TrueCamera TrueCameraOf(const RigCamera& camera, const SimulationConfig& config) {
  TrueCamera t;
  const RigCamera truth = TrueRigCamera(camera, config);
  t.intrinsics = truth.NominalIntrinsics();
  t.focal_mm = truth.focal_mm;
  t.offset = truth.Offset();
  t.cam_from_mount = truth.CamFromMount();
  t.model = config.ImageModelFor(camera.name);
  return t;
}

// A companion star at (separation, position angle) from the primary's catalogue place.
Star CompanionOf(const Star& primary, const CompanionSpec& spec) {
  const double ra = primary.ra_rad, dec = primary.dec_rad;
  const Eigen::Vector3d d = IcrsFromRaDec(ra, dec);
  const Eigen::Vector3d north(-std::sin(dec) * std::cos(ra), -std::sin(dec) * std::sin(ra), std::cos(dec));
  const Eigen::Vector3d east(-std::sin(ra), std::cos(ra), 0);
  const double sep = spec.separation_arcsec * kArcsecToRad;
  const double pa = spec.position_angle_deg * kDegToRad;
  const RaDec c = RaDecFromIcrs(std::cos(sep) * d + std::sin(sep) * (std::cos(pa) * north + std::sin(pa) * east));
  Star s = primary;
  s.ra_rad = c.ra_rad;
  s.dec_rad = c.dec_rad;
  s.mag = primary.mag + spec.delta_mag;
  s.id = primary.id + " companion(sim)";
  s.name = "";
  return s;
}

std::optional<Star> FindStar(const Catalog& catalog, const std::string& key, uint32_t* index) {
  const std::optional<uint32_t> found = catalog.Find(key);
  if (!found) return std::nullopt;
  *index = *found;
  return catalog[*found];
}

ObservedFrame FrameOf(const Rig& rig, const RigExposure& exposure) {
  Site site{rig.site.lon_deg * kDegToRad, rig.site.lat_deg * kDegToRad, rig.site.height_m};
  Weather weather;
  if (rig.weather) {
    weather.pressure_hpa = rig.weather->pressure_hpa;
    weather.temperature_c = rig.weather->temperature_c;
    weather.relative_humidity = rig.weather->relative_humidity;
    weather.wavelength_um = rig.weather->wavelength_um;
  }
  EarthOrientation eop;
  eop.dut1_s = rig.dut1_s.value_or(0.0);
  return ObservedFrame(site, ParseIsoUtc(exposure.time_utc), weather, eop);
}

// FITS form of an ISO 8601 UTC time: "YYYY-MM-DDThh:mm:ss[.sss]" without a zone suffix.
std::string FitsDate(const std::string& iso_utc) {
  std::string text = iso_utc;
  if (!text.empty() && (text.back() == 'Z' || text.back() == 'z')) text.pop_back();
  if (text.size() > 6 && text.compare(text.size() - 6, 6, "+00:00") == 0) text.resize(text.size() - 6);
  return text;
}

}  // namespace

std::string FormatRaHms(double ra_rad) {
  double hours = WrapTwoPi(ra_rad) * kRadToDeg / 15.0;
  long long millis = std::llround(hours * 3600.0 * 1000.0);
  millis %= 24LL * 3600 * 1000;
  char text[32];
  std::snprintf(text, sizeof text, "%02lld %02lld %06.3f", millis / 3600000, (millis / 60000) % 60,
                (millis % 60000) / 1000.0);
  return text;
}

std::string FormatDecDms(double dec_rad) {
  const double deg = dec_rad * kRadToDeg;
  long long centis = std::llround(std::abs(deg) * 3600.0 * 100.0);
  char text[32];
  std::snprintf(text, sizeof text, "%c%02lld %02lld %05.2f", deg < 0 ? '-' : '+', centis / 360000,
                (centis / 6000) % 60, (centis % 6000) / 100.0);
  return text;
}

SimulationResult SimulateRig(const Rig& rig, const Catalog& catalog, const SimulateOptions& options) {
  const SimulationConfig config = ParseSimulationConfig(rig.simulation, rig.source_name);
  for (const auto& [name, unused] : config.cameras) {
    (void)unused;
    rig.Camera(name);  // throws InputError for a camera the rig does not have
  }
  SimulationResult result;
  result.seed = options.seed.value_or(config.seed.value_or(1));
  result.input_rig = RigToJson(rig);
  result.user_rig = rig;
  result.user_rig.simulation = nullptr;
  result.user_rig.description =
      "What a user knows of the simulated observation (skyreg simulate, seed " +
      std::to_string(result.seed) + "): nominal cameras, the mount's REPORTED pointing";

  std::vector<TrueCamera> cameras;
  for (const RigCamera& camera : rig.cameras) cameras.push_back(TrueCameraOf(camera, config));

  // Companions: resolve primaries (primary_rank against the first exposure).
  std::vector<Star> companions;
  std::vector<std::string> companion_primary;
  if (!config.companions.empty()) {
    const ObservedFrame frame = FrameOf(rig, rig.exposures[0]);
    // In-image catalogue stars of each camera, brightest first, predicted once per camera
    // (a rig may inject hundreds of companions by rank).
    std::map<size_t, std::vector<uint32_t>> inside_by_camera;
    for (const CompanionSpec& spec : config.companions) {
      std::optional<Star> primary;
      uint32_t index = 0;
      if (!spec.primary.empty()) {
        primary = FindStar(catalog, spec.primary, &index);
        SKYREG_REQUIRE(primary, rig.source_name << ": simulation.companions: no catalogue star named \""
                                                << spec.primary << "\"");
      } else {
        size_t c = 0;
        while (c < rig.cameras.size() && rig.cameras[c].name != spec.camera) ++c;
        SKYREG_REQUIRE(c < rig.cameras.size(), rig.source_name << ": simulation.companions: unknown camera \""
                                                               << spec.camera << "\"");
        std::vector<uint32_t>& inside = inside_by_camera[c];
        if (inside.empty()) {
          const RigExposure& e0 = rig.exposures[0];
          Eigen::Quaterniond cam_from_enu;
          const double radius = cameras[c].intrinsics.HalfDiagonalFovRad();
          if (rig.cameras[c].pointing) {
            cam_from_enu = CamFromEnuOf(*rig.cameras[c].pointing, frame, radius);
          } else {
            SKYREG_REQUIRE(e0.mount, rig.source_name << ": exposure has no mount pointing");
            cam_from_enu = cameras[c].cam_from_mount * CamFromEnuOf(*e0.mount, frame, radius);
          }
          PredictedMapOptions o;
          o.margin_deg = 0;
          o.mag_max = config.mag_max.value_or(o.mag_max);
          const PredictedMap map = PredictStarMap(catalog, frame, cameras[c].intrinsics, cam_from_enu, o);
          for (const PredictedStar& s : map.stars) if (s.in_image) inside.push_back(s.catalog_index);
        }
        SKYREG_REQUIRE(static_cast<size_t>(spec.primary_rank) <= inside.size(),
                       rig.source_name << ": simulation.companions: primary_rank " << spec.primary_rank
                                       << " but camera " << spec.camera << " sees only " << inside.size()
                                       << " stars");
        index = inside[spec.primary_rank - 1];
        primary = catalog[index];
      }
      companions.push_back(CompanionOf(*primary, spec));
      companion_primary.push_back(primary->id);
    }
  }

  for (size_t e = 0; e < rig.exposures.size(); ++e) {
    const RigExposure& exposure = rig.exposures[e];
    const ObservedFrame frame = FrameOf(rig, exposure);
    const std::array<double, 3> mount_error = DrawError(config.mount_error, DeriveSeed(result.seed, 1000 + e));
    std::optional<RigPointing> reported_mount;
    if (exposure.mount) {
      reported_mount = AddError(*exposure.mount, mount_error);
      result.user_rig.exposures[e].mount = reported_mount;
    }
    for (size_t c = 0; c < rig.cameras.size(); ++c) {
      const RigCamera& camera = rig.cameras[c];
      const TrueCamera& truth = cameras[c];
      const double radius = truth.intrinsics.HalfDiagonalFovRad();
      SimulatedImage out;
      out.camera = camera.name;
      out.exposure = exposure.name;
      out.stem = RigViewStem(rig, camera.name, exposure.name);  // unique per rig (rig.h)

      // True attitude and the pointing a user is told.
      Eigen::Quaterniond cam_from_enu;
      RigPointing reported;
      if (camera.pointing) {
        cam_from_enu = CamFromEnuOf(*camera.pointing, frame, radius);
        reported = AddError(*camera.pointing, DrawError(config.mount_error, DeriveSeed(result.seed, 2000000 + 1024 * e + c)));
        result.user_rig.cameras[c].pointing = reported;
      } else {
        SKYREG_REQUIRE(exposure.mount, rig.source_name << ": exposure " << e << " has no mount pointing and camera "
                                                       << camera.name << " has no own pointing");
        cam_from_enu = truth.cam_from_mount * CamFromEnuOf(*exposure.mount, frame, radius);
        reported = *reported_mount;
      }
      out.true_cam_from_enu = cam_from_enu;
      out.true_intrinsics = truth.intrinsics;
      const Boresight boresight = BoresightOf(cam_from_enu, frame);
      const Eigen::Matrix3d enu_from_icrs =
          EnuFromIcrsAt(frame, boresight.icrs.ra_rad, boresight.icrs.dec_rad, radius);
      const Eigen::Quaterniond cam_from_icrs(cam_from_enu.toRotationMatrix() * enu_from_icrs);

      // Stars: catalogue + companions, widened by the largest render window.
      const ImageModel& model = truth.model;
      PredictedMapOptions map_options;
      map_options.mag_max = config.mag_max.value_or(map_options.mag_max);
      map_options.margin_deg = std::atan(model.max_window_fwhm * model.fwhm_px / std::abs(truth.intrinsics.fx)) * kRadToDeg;
      PredictedMap map = PredictStarMap(catalog, frame, truth.intrinsics, cam_from_enu, map_options);
      const size_t catalogue_count = map.stars.size();
      if (!companions.empty()) {
        PredictedMap extra = PredictStars(companions, frame, truth.intrinsics, cam_from_enu, map_options);
        for (PredictedStar& s : extra.stars) map.stars.push_back(std::move(s));
      }
      if (config.ground) {
        std::erase_if(map.stars, [&](const PredictedStar& s) {
          return s.el_rad * kRadToDeg < std::max(0.0, config.HorizonElevationDeg(s.az_rad * kRadToDeg));
        });
      }
      const std::vector<uint8_t> dark = DarkMask(truth.intrinsics, cam_from_enu, config);
      std::vector<RenderSource> sources;
      for (const PredictedStar& s : map.stars) sources.push_back({s.uv_px.x(), s.uv_px.y(), model.FluxFromMag(s.mag)});
      out.render = Render(truth.intrinsics.width, truth.intrinsics.height, sources, model,
                          DeriveSeed(result.seed, 3000000 + 1024 * e + c), DeriveSeed(result.seed, 4000000 + c),
                          dark.empty() ? nullptr : &dark);
      out.adc_bits = model.adc_bits;
      json stars = json::array();
      for (size_t i = 0; i < map.stars.size(); ++i) {
        TruthStar t;
        t.star = map.stars[i];
        t.render = out.render.sources[i];
        t.companion = i >= catalogue_count;
        if (t.companion) t.primary_id = companion_primary[t.star.catalog_index];
        const PredictedStar& s = t.star;
        json j{{"id", s.id},
               {"name", s.name},
               {"mag", s.mag},
               {"u_px", s.uv_px.x()},
               {"v_px", s.uv_px.y()},
               {"in_image", s.in_image},
               {"flux_e", t.render.flux_e},
               {"peak_e", t.render.peak_e},
               {"transmission", t.render.transmission},
               {"saturated", t.render.saturated},
               {"companion", t.companion},
               {"az_deg", s.az_rad * kRadToDeg},
               {"el_deg", s.el_rad * kRadToDeg},
               {"dir_in_cam", {s.dir_in_cam.x(), s.dir_in_cam.y(), s.dir_in_cam.z()}}};
        if (t.companion) {
          j["primary_id"] = t.primary_id;
        } else {
          j["catalog_index"] = s.catalog_index;
        }
        stars.push_back(std::move(j));
        out.stars.push_back(std::move(t));
      }
      json hot = json::array();
      for (const HotPixel& h : out.render.hot_pixels) hot.push_back({{"u_px", h.u}, {"v_px", h.v}, {"excess_e", h.excess_e}, {"warm", h.warm}});

      // Reported pointing as the capture software would write it.
      Eigen::Quaterniond reported_cam_from_enu = CamFromEnuOf(reported, frame, radius);
      const Boresight reported_boresight = BoresightOf(reported_cam_from_enu, frame);
      MountPointing reported_mount_angles = MountFromCamFromEnu(reported_cam_from_enu);
      const double reported_roll_deg = reported.roll_deg;

      const Intrinsics& k = truth.intrinsics;
      const MountPointing camera_azelroll = MountFromCamFromEnu(cam_from_enu);
      const EquatorialPointing camera_radecroll = EquatorialFromCamFromIcrs(cam_from_icrs);
      out.truth = json{
          {"format", "skyreg-simulation-truth"},
          {"version", 1},
          {"image", out.stem + ".fits"},
          {"seed", result.seed},
          {"camera",
           {{"name", camera.name},
            {"index", c},
            {"width_px", k.width},
            {"height_px", k.height},
            {"focal_mm", truth.focal_mm},
            {"pixel_um", camera.pixel_um},
            {"fx_px", k.fx},
            {"fy_px", k.fy},
            {"cx_px", k.cx},
            {"cy_px", k.cy},
            {"distortion", {{"k1", k.k1}, {"k2", k.k2}, {"k3", k.k3}, {"p1", k.p1}, {"p2", k.p2}}},
            {"projection", ProjectionName(k.projection)},
            {"image_circle_px", k.image_circle_px},
            {"mount_offset_deg", {truth.offset.pan_rad * kRadToDeg, truth.offset.tilt_rad * kRadToDeg, truth.offset.roll_rad * kRadToDeg}},
            {"cam_from_mount", QuaternionJson(truth.cam_from_mount)}}},
          {"exposure", {{"index", e}, {"name", exposure.name}, {"time_utc", exposure.time_utc}, {"exposure_s", model.exposure_s}}},
          {"attitude",
           {{"cam_from_enu", QuaternionJson(cam_from_enu)},
            {"cam_from_icrs", QuaternionJson(cam_from_icrs)},
            {"camera_pointing", {{"az_deg", camera_azelroll.az_rad * kRadToDeg}, {"el_deg", camera_azelroll.el_rad * kRadToDeg}, {"roll_deg", camera_azelroll.roll_rad * kRadToDeg}}},
            {"camera_equatorial", {{"ra_deg", camera_radecroll.ra_rad * kRadToDeg}, {"dec_deg", camera_radecroll.dec_rad * kRadToDeg}, {"roll_deg", camera_radecroll.roll_rad * kRadToDeg}}},
            {"boresight", {{"az_deg", boresight.az_el.az_rad * kRadToDeg}, {"el_deg", boresight.az_el.el_rad * kRadToDeg}, {"ra_deg", boresight.icrs.ra_rad * kRadToDeg}, {"dec_deg", boresight.icrs.dec_rad * kRadToDeg}}}}},
          {"mount_true", exposure.mount ? PointingJson(*exposure.mount) : json(nullptr)},
          {"mount_reported", reported_mount ? PointingJson(*reported_mount) : json(nullptr)},
          {"pointing_reported", PointingJson(reported)},
          {"image_model", ImageModelToJson(model)},
          {"stars", std::move(stars)},
          {"hot_pixels", std::move(hot)},
          {"inputs", result.input_rig}};

      // FITS header: what capture software writes (the nominal lens, the reported pointing).
      const double reported_az_deg = reported.IsHorizontal() ? reported.az_deg : reported_mount_angles.az_rad * kRadToDeg;
      const double reported_el_deg = reported.IsHorizontal() ? reported.el_deg : reported_mount_angles.el_rad * kRadToDeg;
      const double reported_ra_rad = reported.IsHorizontal() ? reported_boresight.icrs.ra_rad : reported.ra_deg * kDegToRad;
      const double reported_dec_rad = reported.IsHorizontal() ? reported_boresight.icrs.dec_rad : reported.dec_deg * kDegToRad;
      out.fits_cards = {
          {"DATE-OBS", FitsDate(exposure.time_utc), "UTC instant the image shows (rendered)"},
          {"TIMESYS", std::string("UTC"), "time scale of DATE-OBS"},
          {"EXPTIME", model.exposure_s, "[s] exposure time"},
          {"SITELAT", rig.site.lat_deg, "[deg] site geodetic latitude"},
          {"SITELONG", rig.site.lon_deg, "[deg] site longitude, east positive"},
          {"SITEELEV", rig.site.height_m, "[m] site height above the ellipsoid"},
          {"FOCALLEN", camera.focal_mm, "[mm] nominal focal length"},
          {"XPIXSZ", camera.pixel_um, "[um] pixel size along x"},
          {"YPIXSZ", camera.pixel_um, "[um] pixel size along y"},
          {"OBJCTAZ", reported_az_deg, "[deg] reported azimuth, north through east"},
          {"OBJCTALT", reported_el_deg, "[deg] reported elevation"},
          {"OBJCTROL", reported_roll_deg, "[deg] reported roll (docs/conventions.md)"},
          {"OBJCTRA", FormatRaHms(reported_ra_rad), "reported RA (ICRS, astrometric) HH MM SS"},
          {"OBJCTDEC", FormatDecDms(reported_dec_rad), "reported Dec (ICRS, astrometric)"},
          {"RA", reported_ra_rad * kRadToDeg, "[deg] reported RA (ICRS)"},
          {"DEC", reported_dec_rad * kRadToDeg, "[deg] reported Dec (ICRS)"},
          {"INSTRUME", camera.name, "camera name in the rig"},
          {"IMAGETYP", std::string("Light Frame"), "image type"},
          {"EGAIN", model.gain_e_per_adu, "[e-/ADU] gain"},
          {"CREATOR", std::string("skyreg simulate"), "simulated image; truth in .truth.json"},
          {"SIMSEED", static_cast<long long>(result.seed), "simulation seed"}};
      if (rig.weather) {
        // Weather as observatory capture software (N.I.N.A.) writes it, for refraction.
        out.fits_cards.push_back({"PRESSURE", rig.weather->pressure_hpa, "[hPa] air pressure"});
        out.fits_cards.push_back({"AMBTEMP", rig.weather->temperature_c, "[degC] ambient temperature"});
        out.fits_cards.push_back({"HUMIDITY", rig.weather->relative_humidity * 100.0, "[%] relative humidity"});
      } else {
        // No atmosphere was simulated: say so, or a solve would assume the standard one.
        out.fits_cards.push_back({"PRESSURE", 0.0, "[hPa] 0: no atmosphere simulated"});
      }
      result.user_rig.cameras[c].images[exposure.name] = out.stem + ".fits";
      result.images.push_back(std::move(out));
    }
  }
  return result;
}

}  // namespace skyreg::simulate
