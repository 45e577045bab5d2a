#include "skyreg/rig/rig.h"

#include <cmath>
#include <initializer_list>
#include <algorithm>
#include <set>
#include <sstream>
#include <string_view>
#include <unordered_map>

#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/output_file.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using nlohmann::json;

// A JSON value together with where it sits in the document, for error messages.
class Node {
 public:
  Node(const json& value, std::string source, std::string path)
      : value_(value), source_(std::move(source)), path_(std::move(path)) {}

  const json& value() const { return value_; }
  const std::string& path() const { return path_; }

  // "rig.json: cameras[1].focal_mm: " prefix for messages about this node.
  std::string Where() const {
    return source_ + ": " + (path_.empty() ? "(top level)" : path_) + ": ";
  }

  Node Child(const std::string& key) const {
    return Node(value_.at(key), source_, path_.empty() ? key : path_ + "." + key);
  }
  Node Element(size_t index) const {
    return Node(value_.at(index), source_, path_ + "[" + std::to_string(index) + "]");
  }

  void RequireObject() const {
    SKYREG_REQUIRE(value_.is_object(), Where() << "expected an object, got " << value_.type_name());
  }
  void RequireArray() const {
    SKYREG_REQUIRE(value_.is_array(), Where() << "expected an array, got " << value_.type_name());
  }

  // Every key of this object must be in `allowed`.
  void CheckKeys(std::initializer_list<const char*> allowed) const {
    RequireObject();
    for (const auto& item : value_.items()) {
      bool known = false;
      for (const char* key : allowed) known = known || item.key() == key;
      if (known) continue;
      std::ostringstream expected;
      for (const char* key : allowed) expected << (expected.tellp() > 0 ? ", " : "") << key;
      SKYREG_REQUIRE(false,
                     source_ << ": " << (path_.empty() ? "" : path_ + ".") << item.key()
                             << ": unknown key (expected one of: " << expected.str() << ")");
    }
  }

  bool Has(const std::string& key) const { return value_.contains(key); }

  Node Required(const std::string& key) const {
    SKYREG_REQUIRE(
        Has(key),
        source_ << ": " << (path_.empty() ? "" : path_ + ".") << key << ": required key missing");
    return Child(key);
  }

  double Number() const {
    SKYREG_REQUIRE(value_.is_number(), Where() << "expected a number, got " << value_.type_name());
    const double number = value_.get<double>();
    SKYREG_REQUIRE(std::isfinite(number), Where() << "expected a finite number");
    return number;
  }
  double NumberIn(double low, double high) const {
    const double number = Number();
    SKYREG_REQUIRE(
        number >= low && number <= high,
        Where() << "expected a value in [" << low << ", " << high << "], got " << number);
    return number;
  }
  double Positive() const {
    const double number = Number();
    SKYREG_REQUIRE(number > 0, Where() << "expected a positive number, got " << number);
    return number;
  }
  int Integer() const {
    SKYREG_REQUIRE(
        value_.is_number_integer(),
        Where() << "expected an integer, got " << value_.type_name() << " " << JsonExcerpt(value_));
    const long long number = value_.get<long long>();
    SKYREG_REQUIRE(number >= -(1LL << 30) && number <= (1LL << 30),
                   Where() << "integer out of range: " << number);
    return static_cast<int>(number);
  }
  std::string String() const {
    SKYREG_REQUIRE(value_.is_string(), Where() << "expected a string, got " << value_.type_name());
    return value_.get<std::string>();
  }
  std::string NonEmptyString() const {
    std::string text = String();
    SKYREG_REQUIRE(!text.empty(), Where() << "expected a non-empty string");
    return text;
  }

 private:
  const json& value_;
  std::string source_;
  std::string path_;
};

std::optional<double> OptionalNumber(const Node& node, const std::string& key) {
  if (!node.Has(key)) return std::nullopt;
  return node.Child(key).Number();
}

RigSite ParseSite(const Node& node) {
  node.CheckKeys({"lon_deg", "lat_deg", "height_m"});
  RigSite site;
  site.lon_deg = node.Required("lon_deg").NumberIn(-180.0, 360.0);
  site.lat_deg = node.Required("lat_deg").NumberIn(-90.0, 90.0);
  site.height_m = node.Required("height_m").NumberIn(-12000.0, 100000.0);
  return site;
}

RigWeather ParseWeather(const Node& node) {
  node.CheckKeys({"pressure_hpa", "temperature_c", "relative_humidity", "wavelength_um"});
  RigWeather weather;
  weather.pressure_hpa = node.Required("pressure_hpa").NumberIn(0.0, 1500.0);
  if (node.Has("temperature_c")) {
    weather.temperature_c = node.Child("temperature_c").NumberIn(-150.0, 200.0);
  }
  if (node.Has("relative_humidity")) {
    weather.relative_humidity = node.Child("relative_humidity").NumberIn(0.0, 1.0);
  }
  if (node.Has("wavelength_um")) {
    weather.wavelength_um = node.Child("wavelength_um").NumberIn(0.1, 1e6);  // as sky's Check
  }
  return weather;
}

RigPointing ParsePointing(const Node& node) {
  node.RequireObject();
  const bool horizontal = node.Has("az_deg") || node.Has("el_deg");
  const bool equatorial = node.Has("ra_deg") || node.Has("dec_deg");
  SKYREG_REQUIRE(horizontal != equatorial,
                 node.Where() << "expected either {az_deg, el_deg, roll_deg} (horizontal) or "
                                 "{ra_deg, dec_deg, roll_deg} (equatorial)");
  RigPointing pointing;
  if (horizontal) {
    node.CheckKeys({"az_deg", "el_deg", "roll_deg"});
    pointing.frame = RigPointing::Frame::kHorizontal;
    pointing.az_deg = node.Required("az_deg").Number();
    pointing.el_deg = node.Required("el_deg").NumberIn(-90.0, 90.0);
  } else {
    node.CheckKeys({"ra_deg", "dec_deg", "roll_deg"});
    pointing.frame = RigPointing::Frame::kEquatorial;
    pointing.ra_deg = node.Required("ra_deg").Number();
    pointing.dec_deg = node.Required("dec_deg").NumberIn(-90.0, 90.0);
  }
  pointing.roll_deg = OptionalNumber(node, "roll_deg").value_or(0.0);
  return pointing;
}

// ISO 8601 UTC, checked by the sky module's parser (form and calendar), with the key path.
std::string ParseTime(const Node& node) {
  const std::string text = node.String();
  try {
    ParseIsoUtc(text);
  } catch (const InputError& error) {
    SKYREG_REQUIRE(false,
                   node.Where() << "expected an ISO 8601 UTC time like "
                                   "\"2016-12-20T15:30:00Z\": "
                                << error.what());
  }
  return text;
}

RigExposure ParseExposure(const Node& node) {
  node.CheckKeys({"name", "time", "mount"});
  RigExposure exposure;
  exposure.name = node.Required("name").NonEmptyString();
  CheckRigName(exposure.name, node.Child("name").Where() + "exposure name");
  exposure.time_utc = ParseTime(node.Required("time"));
  if (node.Has("mount")) exposure.mount = ParsePointing(node.Child("mount"));
  return exposure;
}

RigDistortion ParseDistortion(const Node& node) {
  node.CheckKeys({"k1", "k2", "k3", "p1", "p2"});
  RigDistortion distortion;
  distortion.k1 = OptionalNumber(node, "k1").value_or(0.0);
  distortion.k2 = OptionalNumber(node, "k2").value_or(0.0);
  distortion.k3 = OptionalNumber(node, "k3").value_or(0.0);
  distortion.p1 = OptionalNumber(node, "p1").value_or(0.0);
  distortion.p2 = OptionalNumber(node, "p2").value_or(0.0);
  return distortion;
}

RigCamera ParseCamera(const Node& node,
                      const std::vector<RigExposure>& exposures,
                      bool single_form) {
  node.CheckKeys({"name",
                  "image",
                  "images",
                  "width",
                  "height",
                  "focal_mm",
                  "pixel_um",
                  "cx_px",
                  "cy_px",
                  "principal_point_sigma_px",
                  "distortion",
                  "projection",
                  "image_circle_px",
                  "parity",
                  "mount_offset_deg",
                  "pointing"});
  RigCamera camera;
  camera.name = node.Required("name").NonEmptyString();
  CheckRigName(camera.name, node.Child("name").Where() + "camera name");
  camera.width = node.Required("width").Integer();
  SKYREG_REQUIRE(camera.width > 0, node.Child("width").Where() << "expected a positive width");
  camera.height = node.Required("height").Integer();
  SKYREG_REQUIRE(camera.height > 0, node.Child("height").Where() << "expected a positive height");
  camera.focal_mm = node.Required("focal_mm").Positive();
  camera.pixel_um = node.Required("pixel_um").Positive();
  camera.cx_px = OptionalNumber(node, "cx_px");
  camera.cy_px = OptionalNumber(node, "cy_px");
  if (node.Has("principal_point_sigma_px")) {
    // Ceres weighs the prior by 1 / sigma: 1e-300 made the cost overflow.
    camera.principal_point_sigma_px = node.Child("principal_point_sigma_px").NumberIn(1e-6, 1e9);
  }
  if (node.Has("distortion")) camera.distortion = ParseDistortion(node.Child("distortion"));
  if (node.Has("projection")) {
    camera.projection = ParseProjection(node.Child("projection").NonEmptyString(),
                                        node.Child("projection").Where() + "projection");
  }
  if (node.Has("image_circle_px")) {
    camera.image_circle_px = node.Child("image_circle_px").Positive();
  }
  if (node.Has("parity")) {
    const Node parity = node.Child("parity");
    camera.parity = parity.Integer();
    SKYREG_REQUIRE(camera.parity == 1 || camera.parity == -1,
                   parity.Where() << "expected 1 or -1, got " << camera.parity);
  }
  SKYREG_REQUIRE(!(node.Has("mount_offset_deg") && node.Has("pointing")),
                 node.Where() << "give either mount_offset_deg or pointing, not both");
  if (node.Has("mount_offset_deg")) {
    const Node offsets = node.Child("mount_offset_deg");
    offsets.RequireArray();
    SKYREG_REQUIRE(offsets.value().size() == 3,
                   offsets.Where() << "expected 3 angles [pan_deg, tilt_deg, roll_deg], got "
                                   << offsets.value().size());
    std::array<double, 3> angles{};
    for (size_t i = 0; i < 3; ++i) angles[i] = offsets.Element(i).NumberIn(-180.0, 180.0);
    camera.mount_offset_deg = angles;
  }
  if (node.Has("pointing")) camera.pointing = ParsePointing(node.Child("pointing"));
  // The camera model these values make, in the ranges of a real camera (Ceres aborted on a
  // principal point of 1e9 px; docs/rig-file.md).
  for (const char* key : {"cx_px", "cy_px"}) {
    if (!node.Has(key)) continue;
    const double limit = key[1] == 'x' ? camera.width : camera.height;
    const double value = node.Child(key).Number();
    SKYREG_REQUIRE(value >= -limit && value <= 2 * limit,
                   node.Child(key).Where() << "principal point " << value << " px is far outside "
                                           << "the image (expected " << -limit << " to "
                                           << 2 * limit << ")");
  }
  camera.NominalIntrinsics().CheckPlausible(node.Where() + "camera \"" + camera.name + "\"");

  SKYREG_REQUIRE(!(node.Has("image") && node.Has("images")),
                 node.Where() << "give either image or images, not both");
  if (node.Has("image")) {
    const Node image = node.Child("image");
    SKYREG_REQUIRE(exposures.size() == 1,
                   image.Where() << "a single image is ambiguous with " << exposures.size()
                                 << " exposures; use images: {exposure_name: path}");
    camera.images[exposures[0].name] = image.NonEmptyString();
  }
  if (node.Has("images")) {
    const Node images = node.Child("images");
    SKYREG_REQUIRE(!single_form,
                   images.Where() << "images (per exposure) needs exposures; use image");
    images.RequireObject();
    for (const auto& item : images.value().items()) {
      const Node path = images.Child(item.key());
      bool known = false;
      for (const RigExposure& exposure : exposures) known = known || exposure.name == item.key();
      SKYREG_REQUIRE(known, path.Where() << "no exposure named \"" << item.key() << "\"");
      camera.images[item.key()] = path.NonEmptyString();
    }
  }
  for (const RigExposure& exposure : exposures) {
    SKYREG_REQUIRE(
        camera.pointing || exposure.mount,
        node.Where() << "no nominal pointing: the camera has no pointing and "
                     << (single_form ? std::string("the rig has no mount")
                                     : "exposure \"" + exposure.name + "\" has no mount"));
  }
  return camera;
}

json PointingToJson(const RigPointing& pointing) {
  if (pointing.IsHorizontal()) {
    return {
        {"az_deg", pointing.az_deg}, {"el_deg", pointing.el_deg}, {"roll_deg", pointing.roll_deg}};
  }
  return {
      {"ra_deg", pointing.ra_deg}, {"dec_deg", pointing.dec_deg}, {"roll_deg", pointing.roll_deg}};
}

}  // namespace

RigPointing RigPointing::Horizontal(double az_deg, double el_deg, double roll_deg) {
  RigPointing pointing;
  pointing.frame = Frame::kHorizontal;
  pointing.az_deg = az_deg;
  pointing.el_deg = el_deg;
  pointing.roll_deg = roll_deg;
  return pointing;
}

RigPointing RigPointing::Equatorial(double ra_deg, double dec_deg, double roll_deg) {
  RigPointing pointing;
  pointing.frame = Frame::kEquatorial;
  pointing.ra_deg = ra_deg;
  pointing.dec_deg = dec_deg;
  pointing.roll_deg = roll_deg;
  return pointing;
}

MountPointing RigPointing::ToMount() const {
  SKYREG_CHECK(IsHorizontal(), "ToMount() of an equatorial pointing");
  return {az_deg * kDegToRad, el_deg * kDegToRad, roll_deg * kDegToRad};
}

EquatorialPointing RigPointing::ToEquatorial() const {
  SKYREG_CHECK(!IsHorizontal(), "ToEquatorial() of a horizontal pointing");
  return {ra_deg * kDegToRad, dec_deg * kDegToRad, roll_deg * kDegToRad};
}

Eigen::Quaterniond RigPointing::CamFromFrame() const {
  return IsHorizontal() ? CamFromEnuFromMount(ToMount())
                        : CamFromIcrsFromEquatorial(ToEquatorial());
}

Intrinsics RigCamera::NominalIntrinsics() const {
  Intrinsics intrinsics = Intrinsics::FromNominal(focal_mm, pixel_um, width, height);
  if (cx_px) intrinsics.cx = *cx_px;
  if (cy_px) intrinsics.cy = *cy_px;
  if (distortion) {
    intrinsics.k1 = distortion->k1;
    intrinsics.k2 = distortion->k2;
    intrinsics.k3 = distortion->k3;
    intrinsics.p1 = distortion->p1;
    intrinsics.p2 = distortion->p2;
  }
  intrinsics.projection = projection;
  if (image_circle_px) intrinsics.image_circle_px = *image_circle_px;
  if (parity < 0) intrinsics.fx = -intrinsics.fx;
  return intrinsics;
}

MountOffset RigCamera::Offset() const {
  if (!mount_offset_deg) return {};
  return {(*mount_offset_deg)[0] * kDegToRad,
          (*mount_offset_deg)[1] * kDegToRad,
          (*mount_offset_deg)[2] * kDegToRad};
}

Eigen::Quaterniond RigCamera::CamFromMount() const { return skyreg::CamFromMount(Offset()); }

const RigExposure& Rig::Exposure(std::string_view name) const {
  for (const RigExposure& exposure : exposures) {
    if (exposure.name == name) return exposure;
  }
  SKYREG_REQUIRE(false, source_name << ": no exposure named \"" << name << "\"");
  throw InternalError("unreachable");
}

const RigCamera& Rig::Camera(std::string_view name) const {
  for (const RigCamera& camera : cameras) {
    if (camera.name == name) return camera;
  }
  SKYREG_REQUIRE(false, source_name << ": no camera named \"" << name << "\"");
  throw InternalError("unreachable");
}

std::optional<std::filesystem::path> Rig::ImagePath(const RigCamera& camera,
                                                    const RigExposure& exposure) const {
  const auto found = camera.images.find(exposure.name);
  if (found == camera.images.end()) return std::nullopt;
  return base_dir / std::filesystem::path(found->second);
}

RigAttitude Rig::NominalAttitude(const RigCamera& camera, const RigExposure& exposure) const {
  RigAttitude attitude;
  if (camera.pointing) {
    attitude.frame = camera.pointing->frame;
    attitude.cam_from_frame = camera.pointing->CamFromFrame();
    return attitude;
  }
  SKYREG_REQUIRE(exposure.mount.has_value(),
                 source_name << ": camera \"" << camera.name << "\" has no pointing and exposure \""
                             << exposure.name << "\" no mount");
  attitude.frame = exposure.mount->frame;
  attitude.cam_from_frame = (camera.CamFromMount() * exposure.mount->CamFromFrame()).normalized();
  return attitude;
}

Site SiteOf(const Rig& rig) {
  Site site;
  site.lon_rad = rig.site.lon_deg * kDegToRad;
  site.lat_rad = rig.site.lat_deg * kDegToRad;
  site.height_m = rig.site.height_m;
  return site;
}

Weather WeatherOf(const Rig& rig) {
  Weather weather;
  if (!rig.weather) return weather;  // pressure 0: refraction off
  weather.pressure_hpa = rig.weather->pressure_hpa;
  weather.temperature_c = rig.weather->temperature_c;
  weather.relative_humidity = rig.weather->relative_humidity;
  weather.wavelength_um = rig.weather->wavelength_um;
  return weather;
}

EarthOrientation EarthOrientationOf(const Rig& rig) {
  EarthOrientation orientation;
  orientation.dut1_s = rig.dut1_s.value_or(0.0);
  return orientation;
}

UtcTime UtcOf(const RigExposure& exposure) { return ParseIsoUtc(exposure.time_utc); }

void CheckRigName(std::string_view name, const std::string& where) {
  auto quoted = [&] {
    std::string q;  // the name as text a terminal shows safely (no control bytes), cut at 80
    for (unsigned char c : name.substr(0, 80)) {
      q += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
    }
    return "\"" + q + (name.size() > 80 ? "...\"" : "\"");
  };
  SKYREG_REQUIRE(!name.empty() && name.size() <= kMaxRigNameLength,
                 where << " " << quoted() << ": expected 1.." << kMaxRigNameLength
                       << " characters, got " << name.size());
  for (unsigned char c : name) {
    const bool ok = std::isalnum(c) || c == '_' || c == '-' || c == '.';
    SKYREG_REQUIRE(ok && c < 0x80,
                   where << " " << quoted()
                         << ": names become file names; use only letters A-Z a-z, digits, '_', "
                            "'-' and '.' (no '/', spaces or other characters)");
  }
  SKYREG_REQUIRE(name.front() != '.' && name.front() != '-',
                 where << " " << quoted() << ": must not start with '.' or '-'");
}

void AddRigImageInputs(const Rig& rig, FileRoles& roles) {
  for (const RigExposure& exposure : rig.exposures) {
    for (const RigCamera& camera : rig.cameras) {
      if (std::optional<std::filesystem::path> image = rig.ImagePath(camera, exposure)) {
        roles.AddInput(*image, "image of camera " + camera.name +
                                   (rig.IsSingleExposure() ? "" : " (exposure " + exposure.name + ")"));
      }
    }
  }
}

std::string RigViewStem(const Rig& rig, std::string_view camera, std::string_view exposure) {
  std::string stem(camera);
  if (!rig.IsSingleExposure() && !exposure.empty()) stem.append("_").append(exposure);
  return stem;
}

std::string RigPairStem(const Rig& rig,
                        std::string_view camera_i,
                        std::string_view camera_j,
                        std::string_view exposure) {
  std::string stem(camera_i);
  stem.append("_").append(camera_j);
  if (!rig.IsSingleExposure()) stem.append("_").append(exposure);
  return stem;
}

void CheckRigFileStems(const Rig& rig) {
  // Views: every camera x exposure (at most kMaxRigViews).
  std::unordered_map<std::string, std::string> views;
  for (const RigCamera& camera : rig.cameras) {
    for (const RigExposure& exposure : rig.exposures) {
      const std::string stem = RigViewStem(rig, camera.name, exposure.name);
      const std::string who = "camera \"" + camera.name + "\" in exposure \"" + exposure.name + "\"";
      auto [it, added] = views.emplace(stem, who);
      SKYREG_REQUIRE(added, rig.source_name << ": " << who << " and " << it->second
                                            << " would write the same files (\"" << stem
                                            << ".wcs\"); rename one");
    }
  }
  // Pairs: "ci_cj" = "ck_cl" with ci != ck needs one camera name to be another's followed by
  // '_' ("a" and "a_b"); only then are the (N^2) pair stems compared.
  std::vector<std::string> names;
  for (const RigCamera& camera : rig.cameras) names.push_back(camera.name);
  std::sort(names.begin(), names.end());
  // Names with the prefix a sort right after a, together.
  const std::string* shorter = nullptr;
  const std::string* longer = nullptr;
  for (size_t i = 0; i < names.size() && longer == nullptr; ++i) {
    for (size_t j = i + 1; j < names.size() && longer == nullptr; ++j) {
      const std::string& a = names[i];
      const std::string& b = names[j];
      if (b.size() <= a.size() || b.compare(0, a.size(), a) != 0) break;
      if (b[a.size()] == '_') shorter = &a, longer = &b;
    }
  }
  if (longer == nullptr) return;
  const double pair_stems = 0.5 * static_cast<double>(rig.cameras.size()) *
                            static_cast<double>(rig.cameras.size()) *
                            static_cast<double>(rig.exposures.size());
  SKYREG_REQUIRE(pair_stems <= 2e6,
                 rig.source_name << ": camera names \"" << *shorter << "\" and \"" << *longer
                                 << "\": a name that is another's followed by '_' can make two "
                                    "camera pairs write the same residuals file; rename one");
  std::unordered_map<std::string, std::string> pairs;
  for (const RigExposure& exposure : rig.exposures) {
    for (size_t i = 0; i < rig.cameras.size(); ++i) {
      for (size_t j = i + 1; j < rig.cameras.size(); ++j) {
        const std::string stem =
            RigPairStem(rig, rig.cameras[i].name, rig.cameras[j].name, exposure.name);
        const std::string who = "cameras \"" + rig.cameras[i].name + "\" and \"" + rig.cameras[j].name + "\"";
        auto [it, added] = pairs.emplace(stem, who);
        SKYREG_REQUIRE(added, rig.source_name << ": " << who << " and " << it->second
                                              << " would write the same file (\"residuals_"
                                              << stem << ".png\"); rename one");
      }
    }
  }
}

Rig ParseRig(const json& document,
             std::string_view source_name,
             const std::filesystem::path& base_dir) {
  const Node root(document, std::string(source_name), "");
  root.CheckKeys({"skyreg_rig_version",
                  "description",
                  "site",
                  "weather",
                  "time",
                  "mount",
                  "exposures",
                  "cameras",
                  "dut1_s",
                  "simulation"});
  Rig rig;
  rig.source_name = source_name;
  rig.base_dir = base_dir;
  if (root.Has("skyreg_rig_version")) {
    const Node version = root.Child("skyreg_rig_version");
    SKYREG_REQUIRE(version.Integer() == kRigFileVersion,
                   version.Where() << "unsupported version " << JsonExcerpt(version.value())
                                   << " (this skyreg reads version " << kRigFileVersion << ")");
  }
  if (root.Has("description")) rig.description = root.Child("description").String();
  rig.site = ParseSite(root.Required("site"));
  if (root.Has("weather")) rig.weather = ParseWeather(root.Child("weather"));
  if (root.Has("dut1_s")) rig.dut1_s = root.Child("dut1_s").NumberIn(-1.0, 1.0);

  const bool single_form = !root.Has("exposures");
  if (single_form) {
    RigExposure exposure;
    exposure.time_utc = ParseTime(root.Required("time"));
    if (root.Has("mount")) exposure.mount = ParsePointing(root.Child("mount"));
    rig.exposures.push_back(exposure);
  } else {
    SKYREG_REQUIRE(!root.Has("time") && !root.Has("mount"),
                   source_name << ": " << (root.Has("time") ? "time" : "mount")
                               << ": not allowed together with exposures (give each exposure "
                                  "its own time and mount)");
    const Node list = root.Child("exposures");
    list.RequireArray();
    SKYREG_REQUIRE(!list.value().empty(), list.Where() << "expected at least one exposure");
    std::set<std::string> names;
    for (size_t i = 0; i < list.value().size(); ++i) {
      RigExposure exposure = ParseExposure(list.Element(i));
      SKYREG_REQUIRE(names.insert(exposure.name).second,
                     list.Element(i).Child("name").Where()
                         << "duplicate exposure name \"" << exposure.name << "\"");
      rig.exposures.push_back(std::move(exposure));
    }
  }

  const Node cameras = root.Required("cameras");
  cameras.RequireArray();
  SKYREG_REQUIRE(!cameras.value().empty(), cameras.Where() << "expected at least one camera");
  SKYREG_REQUIRE(cameras.value().size() <= kMaxRigCameras,
                 cameras.Where() << cameras.value().size() << " cameras: at most " << kMaxRigCameras
                                 << " per rig (docs/limits.md)");
  SKYREG_REQUIRE(cameras.value().size() * std::max<size_t>(rig.exposures.size(), 1) <= kMaxRigViews,
                 cameras.Where() << cameras.value().size() << " cameras x " << rig.exposures.size()
                                 << " exposures: at most " << kMaxRigViews
                                 << " images per rig (docs/limits.md)");
  std::set<std::string> camera_names;
  for (size_t i = 0; i < cameras.value().size(); ++i) {
    RigCamera camera = ParseCamera(cameras.Element(i), rig.exposures, single_form);
    SKYREG_REQUIRE(camera_names.insert(camera.name).second,
                   cameras.Element(i).Child("name").Where()
                       << "duplicate camera name \"" << camera.name << "\"");
    rig.cameras.push_back(std::move(camera));
  }

  CheckRigFileStems(rig);
  if (root.Has("simulation")) {
    root.Child("simulation").RequireObject();
    rig.simulation = document.at("simulation");
  }
  return rig;
}

Rig ReadRigFile(const std::filesystem::path& path) {
  const std::string text = ReadFileToString(path);
  const json document = ParseJson(text, path.string());
  return ParseRig(document, path.string(), path.parent_path());
}

json RigToJson(const Rig& rig) {
  json document;
  document["skyreg_rig_version"] = kRigFileVersion;
  if (!rig.description.empty()) document["description"] = rig.description;
  document["site"] = {{"lon_deg", rig.site.lon_deg},
                      {"lat_deg", rig.site.lat_deg},
                      {"height_m", rig.site.height_m}};
  if (rig.weather) {
    document["weather"] = {{"pressure_hpa", rig.weather->pressure_hpa},
                           {"temperature_c", rig.weather->temperature_c},
                           {"relative_humidity", rig.weather->relative_humidity},
                           {"wavelength_um", rig.weather->wavelength_um}};
  }
  if (rig.dut1_s) document["dut1_s"] = *rig.dut1_s;
  const bool single_form = rig.IsSingleExposure();
  if (single_form) {
    document["time"] = rig.exposures[0].time_utc;
    if (rig.exposures[0].mount) document["mount"] = PointingToJson(*rig.exposures[0].mount);
  } else {
    json exposures = json::array();
    for (const RigExposure& exposure : rig.exposures) {
      json entry = {{"name", exposure.name}, {"time", exposure.time_utc}};
      if (exposure.mount) entry["mount"] = PointingToJson(*exposure.mount);
      exposures.push_back(entry);
    }
    document["exposures"] = exposures;
  }
  json cameras = json::array();
  for (const RigCamera& camera : rig.cameras) {
    json entry = {{"name", camera.name},
                  {"width", camera.width},
                  {"height", camera.height},
                  {"focal_mm", camera.focal_mm},
                  {"pixel_um", camera.pixel_um}};
    if (single_form) {
      if (!camera.images.empty()) entry["image"] = camera.images.begin()->second;
    } else if (!camera.images.empty()) {
      entry["images"] = json(camera.images);
    }
    if (camera.cx_px) entry["cx_px"] = *camera.cx_px;
    if (camera.cy_px) entry["cy_px"] = *camera.cy_px;
    if (camera.principal_point_sigma_px) {
      entry["principal_point_sigma_px"] = *camera.principal_point_sigma_px;
    }
    if (camera.distortion) {
      entry["distortion"] = {{"k1", camera.distortion->k1},
                             {"k2", camera.distortion->k2},
                             {"k3", camera.distortion->k3},
                             {"p1", camera.distortion->p1},
                             {"p2", camera.distortion->p2}};
    }
    if (IsFisheye(camera.projection)) entry["projection"] = ProjectionName(camera.projection);
    if (camera.image_circle_px) entry["image_circle_px"] = *camera.image_circle_px;
    if (camera.parity != 1) entry["parity"] = camera.parity;
    if (camera.mount_offset_deg) entry["mount_offset_deg"] = *camera.mount_offset_deg;
    if (camera.pointing) entry["pointing"] = PointingToJson(*camera.pointing);
    cameras.push_back(entry);
  }
  document["cameras"] = cameras;
  if (!rig.simulation.is_null()) document["simulation"] = rig.simulation;
  return document;
}

void WriteRigFile(const std::filesystem::path& path, const Rig& rig) {
  WriteFileAtomically(path, RigToJson(rig).dump(2) + "\n");
}

}  // namespace skyreg
