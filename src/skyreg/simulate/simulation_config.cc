#include "skyreg/simulate/simulation_config.h"

#include <cmath>
#include <limits>
#include <set>

#include "skyreg/util/error.h"

namespace skyreg::simulate {
namespace {

using nlohmann::json;

// Reads the keys of one JSON object strictly: every key must be read, types and ranges are
// checked, and messages name the full key path.
class ObjectReader {
 public:
  ObjectReader(const json& object, std::string path) : object_(object), path_(std::move(path)) {
    SKYREG_REQUIRE(object.is_object(), path_ << ": expected a JSON object, got " << object.type_name());
  }

  const json* Get(const std::string& key) {
    used_.insert(key);
    auto it = object_.find(key);
    return it == object_.end() ? nullptr : &*it;
  }
  std::string PathOf(const std::string& key) const { return path_ + "." + key; }

  std::optional<double> Number(const std::string& key, double min, double max) {
    const json* value = Get(key);
    if (!value) return std::nullopt;
    SKYREG_REQUIRE(value->is_number(), PathOf(key) << ": expected a number, got " << value->type_name());
    const double x = value->get<double>();
    SKYREG_REQUIRE(std::isfinite(x) && x >= min && x <= max,
                   PathOf(key) << ": expected a number in [" << min << ", " << max << "], got " << x);
    return x;
  }
  std::optional<bool> Bool(const std::string& key) {
    const json* value = Get(key);
    if (!value) return std::nullopt;
    SKYREG_REQUIRE(value->is_boolean(), PathOf(key) << ": expected true or false, got " << value->type_name());
    return value->get<bool>();
  }
  std::optional<std::string> String(const std::string& key) {
    const json* value = Get(key);
    if (!value) return std::nullopt;
    SKYREG_REQUIRE(value->is_string(), PathOf(key) << ": expected a string, got " << value->type_name());
    return value->get<std::string>();
  }
  template <size_t N>
  std::optional<std::array<double, N>> Array(const std::string& key, double min, double max) {
    const json* value = Get(key);
    if (!value) return std::nullopt;
    SKYREG_REQUIRE(value->is_array() && value->size() == N,
                   PathOf(key) << ": expected an array of " << N << " numbers");
    std::array<double, N> out;
    for (size_t i = 0; i < N; ++i) {
      SKYREG_REQUIRE((*value)[i].is_number(), PathOf(key) << "[" << i << "]: expected a number");
      out[i] = (*value)[i].get<double>();
      SKYREG_REQUIRE(std::isfinite(out[i]) && out[i] >= min && out[i] <= max,
                     PathOf(key) << "[" << i << "]: expected a number in [" << min << ", " << max
                                 << "], got " << out[i]);
    }
    return out;
  }
  void Finish() const {
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      SKYREG_REQUIRE(used_.count(it.key()), PathOf(it.key()) << ": unknown key");
    }
  }

 private:
  const json& object_;
  std::string path_;
  std::set<std::string> used_;
};

template <typename T>
void Set(const std::optional<T>& value, T* field) {
  if (value) *field = *value;
}

}  // namespace

void ApplyImageModelJson(const json& object, const std::string& path, ImageModel* m) {
  if (object.is_null()) return;
  ObjectReader r(object, path);
  if (auto psf = r.String("psf")) m->psf = ParsePsfType(*psf, r.PathOf("psf"));
  Set(r.Number("fwhm_px", 0.3, 200), &m->fwhm_px);
  Set(r.Number("moffat_beta", 1.01, 50), &m->moffat_beta);
  Set(r.Number("zero_point_mag", -10, 40), &m->zero_point_mag);
  Set(r.Number("exposure_s", 1e-6, 1e5), &m->exposure_s);
  Set(r.Number("sky_e_per_px_s", 0, 1e7), &m->sky_e_per_px_s);
  Set(r.Number("read_noise_e", 0, 1e4), &m->read_noise_e);
  Set(r.Number("gain_e_per_adu", 1e-3, 1e4), &m->gain_e_per_adu);
  Set(r.Number("bias_adu", 0, 65534), &m->bias_adu);
  Set(r.Number("full_well_e", 1, 1e13), &m->full_well_e);
  Set(r.Bool("noise"), &m->noise);
  Set(r.Bool("quantize"), &m->quantize);
  Set(r.Number("poisson_exact_below_e", 0, 1e9), &m->poisson_exact_below_e);
  Set(r.Number("hot_pixel_fraction", 0, 0.01), &m->hot_pixel_fraction);
  Set(r.Number("hot_pixel_e", 0, 1e9), &m->hot_pixel_e);
  Set(r.Number("warm_pixel_fraction", 0, 0.01), &m->warm_pixel_fraction);
  Set(r.Number("warm_pixel_e", 0, 1e9), &m->warm_pixel_e);
  Set(r.Number("column_noise_e", 0, 1e6), &m->column_noise_e);
  if (auto bits = r.Number("adc_bits", 8, 16)) {
    SKYREG_REQUIRE(std::floor(*bits) == *bits, r.PathOf("adc_bits") << ": expected a whole number");
    m->adc_bits = static_cast<int>(*bits);
  }
  Set(r.Number("vignetting_corner_loss", 0, 0.99), &m->vignetting_corner_loss);
  if (const json* cloud = r.Get("cloud")) {
    ObjectReader c(*cloud, r.PathOf("cloud"));
    Set(c.Number("extinction_mag", 0, 20), &m->cloud.extinction_mag);
    Set(c.Number("direction_deg", -360, 360), &m->cloud.direction_deg);
    Set(c.Number("offset_px", -1e6, 1e6), &m->cloud.offset_px);
    Set(c.Number("edge_width_px", 1e-3, 1e6), &m->cloud.edge_width_px);
    c.Finish();
  }
  r.Finish();
  try {
    m->Check();
  } catch (const InputError& e) {
    throw InputError(path + ": " + e.what());
  }
}

json ImageModelToJson(const ImageModel& m) {
  return json{{"psf", PsfTypeName(m.psf)},
              {"fwhm_px", m.fwhm_px},
              {"moffat_beta", m.moffat_beta},
              {"zero_point_mag", m.zero_point_mag},
              {"exposure_s", m.exposure_s},
              {"sky_e_per_px_s", m.sky_e_per_px_s},
              {"read_noise_e", m.read_noise_e},
              {"gain_e_per_adu", m.gain_e_per_adu},
              {"bias_adu", m.bias_adu},
              {"full_well_e", m.full_well_e},
              {"noise", m.noise},
              {"quantize", m.quantize},
              {"poisson_exact_below_e", m.poisson_exact_below_e},
              {"hot_pixel_fraction", m.hot_pixel_fraction},
              {"hot_pixel_e", m.hot_pixel_e},
              {"warm_pixel_fraction", m.warm_pixel_fraction},
              {"warm_pixel_e", m.warm_pixel_e},
              {"column_noise_e", m.column_noise_e},
              {"adc_bits", m.adc_bits},
              {"vignetting_corner_loss", m.vignetting_corner_loss},
              {"cloud",
               {{"extinction_mag", m.cloud.extinction_mag},
                {"direction_deg", m.cloud.direction_deg},
                {"offset_px", m.cloud.offset_px},
                {"edge_width_px", m.cloud.edge_width_px}}}};
}

ImageModel SimulationConfig::ImageModelFor(const std::string& camera_name) const {
  ImageModel model;
  ApplyImageModelJson(image_defaults, "simulation.image", &model);
  auto it = cameras.find(camera_name);
  if (it != cameras.end()) {
    ApplyImageModelJson(it->second.image, "simulation.cameras." + camera_name + ".image", &model);
  }
  return model;
}

double SimulationConfig::HorizonElevationDeg(double az_deg) const {
  if (horizon.empty()) return 0.0;
  const double az = az_deg - 360.0 * std::floor(az_deg / 360.0);
  auto on_segment = [](const std::array<double, 2>& a, double b_az, double b_el, double x) {
    const double t = b_az > a[0] ? (x - a[0]) / (b_az - a[0]) : 0.0;
    return a[1] + t * (b_el - a[1]);
  };
  // The segment [a, b] holding az, between two points of the profile.
  for (size_t i = 0; i + 1 < horizon.size(); ++i) {
    const std::array<double, 2>& a = horizon[i];
    const std::array<double, 2>& b = horizon[i + 1];
    if (az >= a[0] && az <= b[0]) return on_segment(a, b[0], b[1], az);
  }
  // Else az is after the last point or before the first: the segment from the last point to
  // the first across 360.
  const std::array<double, 2>& last = horizon.back();
  const std::array<double, 2>& first = horizon.front();
  return on_segment(last, first[0] + 360.0, first[1], az < last[0] ? az + 360.0 : az);
}

SimulationConfig ParseSimulationConfig(const json& simulation, std::string_view source) {
  SimulationConfig config;
  config.image_defaults = json::object();
  if (simulation.is_null()) return config;
  const std::string root = std::string(source) + ": simulation";
  ObjectReader r(simulation, root);
  if (auto seed = r.Number("seed", 0, 9007199254740992.0)) {
    SKYREG_REQUIRE(std::floor(*seed) == *seed, r.PathOf("seed") << ": expected a whole number");
    config.seed = static_cast<uint64_t>(*seed);
  }
  config.mag_max = r.Number("mag_max", -30, 30);
  Set(r.Bool("ground"), &config.ground);
  if (const json* horizon = r.Get("horizon")) {
    const std::string path = r.PathOf("horizon");
    SKYREG_REQUIRE(horizon->is_array() && horizon->size() >= 2,
                   path << ": expected an array of at least 2 [az_deg, el_deg] points");
    for (size_t i = 0; i < horizon->size(); ++i) {
      const json& p = (*horizon)[i];
      SKYREG_REQUIRE(p.is_array() && p.size() == 2 && p[0].is_number() && p[1].is_number(),
                     path << "[" << i << "]: expected [az_deg, el_deg]");
      const double az = p[0].get<double>(), el = p[1].get<double>();
      SKYREG_REQUIRE(std::isfinite(az) && az >= 0 && az < 360 && std::isfinite(el) && el >= -10 && el <= 90,
                     path << "[" << i << "]: expected az in [0, 360) and el in [-10, 90] degrees, got [" << az
                          << ", " << el << "]");
      SKYREG_REQUIRE(i == 0 || az > config.horizon.back()[0],
                     path << "[" << i << "]: azimuths must increase, got " << az << " after "
                          << config.horizon.back()[0]);
      config.horizon.push_back({az, el});
    }
    config.ground = true;
  }
  if (const json* error = r.Get("mount_error")) {
    ObjectReader e(*error, r.PathOf("mount_error"));
    Set(e.Array<3>("sigma_deg", 0, 10), &config.mount_error.sigma_deg);
    Set(e.Array<3>("bias_deg", -10, 10), &config.mount_error.bias_deg);
    Set(e.Number("max_abs_deg", 0, 10), &config.mount_error.max_abs_deg);
    e.Finish();
  }
  if (const json* image = r.Get("image")) {
    ImageModel check;
    ApplyImageModelJson(*image, r.PathOf("image"), &check);  // validates now
    config.image_defaults = *image;
  }
  if (const json* cameras = r.Get("cameras")) {
    SKYREG_REQUIRE(cameras->is_object(), r.PathOf("cameras") << ": expected an object keyed by camera name");
    for (auto it = cameras->begin(); it != cameras->end(); ++it) {
      const std::string path = r.PathOf("cameras") + "." + it.key();
      ObjectReader c(it.value(), path);
      TrueCameraOverride o;
      o.focal_mm = c.Number("focal_mm", 1e-3, 1e6);
      o.cx_px = c.Number("cx_px", -1e6, 1e6);
      o.cy_px = c.Number("cy_px", -1e6, 1e6);
      if (const json* d = c.Get("distortion")) {
        ObjectReader dr(*d, c.PathOf("distortion"));
        std::array<double, 5> k{0, 0, 0, 0, 0};
        const char* names[5] = {"k1", "k2", "k3", "p1", "p2"};
        for (int i = 0; i < 5; ++i) Set(dr.Number(names[i], -10, 10), &k[i]);
        dr.Finish();
        o.distortion = k;
      }
      if (auto projection = c.String("projection")) {
        o.projection = ParseProjection(*projection, c.PathOf("projection"));
      }
      o.image_circle_px = c.Number("image_circle_px", 1e-3, 1e7);
      if (auto parity = c.Number("parity", -1, 1)) {
        SKYREG_REQUIRE(*parity == 1 || *parity == -1, c.PathOf("parity") << ": expected 1 or -1");
        o.parity = static_cast<int>(*parity);
      }
      o.mount_offset_deg = c.Array<3>("mount_offset_deg", -180, 180);
      if (const json* image = c.Get("image")) {
        ImageModel check;
        ApplyImageModelJson(*image, c.PathOf("image"), &check);
        o.image = *image;
      }
      c.Finish();
      config.cameras[it.key()] = o;
    }
  }
  if (const json* companions = r.Get("companions")) {
    SKYREG_REQUIRE(companions->is_array(), r.PathOf("companions") << ": expected an array");
    for (size_t i = 0; i < companions->size(); ++i) {
      const std::string path = r.PathOf("companions") + "[" + std::to_string(i) + "]";
      ObjectReader c((*companions)[i], path);
      CompanionSpec s;
      Set(c.String("primary"), &s.primary);
      if (auto rank = c.Number("primary_rank", 1, 100000)) {
        SKYREG_REQUIRE(std::floor(*rank) == *rank, c.PathOf("primary_rank") << ": expected a whole number");
        s.primary_rank = static_cast<int>(*rank);
      }
      Set(c.String("camera"), &s.camera);
      SKYREG_REQUIRE(s.primary.empty() != (s.primary_rank == 0),
                     path << ": give exactly one of \"primary\" (a name or id) and \"primary_rank\"");
      SKYREG_REQUIRE(s.primary_rank == 0 || !s.camera.empty(),
                     path << ": \"primary_rank\" needs \"camera\"");
      auto separation = c.Number("separation_arcsec", 1e-3, 3600);
      SKYREG_REQUIRE(separation, path << ".separation_arcsec: required key missing");
      s.separation_arcsec = *separation;
      Set(c.Number("position_angle_deg", -360, 360), &s.position_angle_deg);
      Set(c.Number("delta_mag", -10, 15), &s.delta_mag);
      c.Finish();
      config.companions.push_back(s);
    }
  }
  r.Finish();
  return config;
}

RigCamera TrueRigCamera(const RigCamera& nominal, const SimulationConfig& config) {
  RigCamera truth = nominal;
  auto it = config.cameras.find(nominal.name);
  if (it == config.cameras.end()) return truth;
  const TrueCameraOverride& o = it->second;
  if (o.focal_mm) truth.focal_mm = *o.focal_mm;
  if (o.cx_px) truth.cx_px = *o.cx_px;
  if (o.cy_px) truth.cy_px = *o.cy_px;
  if (o.distortion) {
    const auto& k = *o.distortion;
    truth.distortion = RigDistortion{k[0], k[1], k[2], k[3], k[4]};
  }
  if (o.projection) truth.projection = *o.projection;
  if (o.image_circle_px) truth.image_circle_px = *o.image_circle_px;
  if (o.parity) truth.parity = *o.parity;
  if (o.mount_offset_deg) truth.mount_offset_deg = *o.mount_offset_deg;
  return truth;
}

}  // namespace skyreg::simulate
