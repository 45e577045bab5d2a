// skyreg/rig/rig.h: the rig file: one JSON document describing an observation.
//
// What: a site, the weather, one exposure (a `time` and the `mount` pointing) or several
// (`exposures`, each with a name, time and mount pointing), the cameras on the mount (name,
// image file(s), size, nominal focal length and pixel pitch, optional principal point,
// distortion, parity hint, and either small mounting offsets from the mount frame or an
// absolute pointing), an optional dUT1 and an optional `simulation` object that is passed
// through untouched for the simulate module. The schema, with a full example, is
// docs/rig-file.md; src/skyreg/rig/testdata/example_rig.json is that example.
//
// Units and conventions (docs/conventions.md): angles in degrees in the file and in these
// structs (the file's own numbers, so writing gives back what was read); conversions to the
// camera module's radian types are the To...() helpers. Site longitude east-positive, latitude
// geodetic, height above the ellipsoid. Times are ISO 8601 UTC strings as written
// ("YYYY-MM-DDTHH:MM:SS[.fff]" + "Z" or "+00:00"), validated at parse time with the sky
// module's ParseIsoUtc; SiteOf / WeatherOf / EarthOrientationOf / UtcOf give the sky module's
// types.
//
// Failure: every problem with the document (unknown key, missing required key, wrong type,
// value out of range, duplicate or unknown names) throws InputError whose message starts with
// the source name and the key path, e.g. "rig.json: cameras[1].focal_mm: required key missing".
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/sky/observed.h"
#include "skyreg/sky/time.h"

namespace skyreg {
class FileRoles;  // util/output_file.h
}  // namespace skyreg

namespace skyreg {

// Resource limits of one rig (docs/limits.md): registration costs ~9 ms of CPU per camera
// (register_scaling_benchmark, 500 cameras 4.4 s), so 4096 cameras stay within a minute.
inline constexpr size_t kMaxRigCameras = 4096;
inline constexpr size_t kMaxRigViews = 100000;  // cameras x exposures

inline constexpr int kRigFileVersion = 1;  // "skyreg_rig_version" written by WriteRigFile

struct RigSite {
  double lon_deg = 0;   // east-positive longitude, degrees, [-180, 360)
  double lat_deg = 0;   // geodetic latitude, degrees, [-90, 90]
  double height_m = 0;  // height above the ellipsoid, metres
  bool operator==(const RigSite&) const = default;
};

// Weather for refraction. Only pressure_hpa is required in the file; the others default to the
// sky module's defaults. pressure_hpa = 0 turns refraction off.
struct RigWeather {
  double pressure_hpa = 0;         // local pressure, hPa, >= 0
  double temperature_c = 10;       // ambient temperature, deg C
  double relative_humidity = 0.5;  // 0..1
  double wavelength_um = 0.55;     // effective wavelength, micrometres, [0.1, 1e6]
  bool operator==(const RigWeather&) const = default;
};

// A pointing as written in the file: horizontal {az_deg, el_deg, roll_deg} (mount pointing,
// frame ENU) or equatorial {ra_deg, dec_deg, roll_deg} (frame ICRS).
struct RigPointing {
  enum class Frame { kHorizontal, kEquatorial };
  Frame frame = Frame::kHorizontal;
  double az_deg = 0;    // horizontal only
  double el_deg = 0;    // horizontal only
  double ra_deg = 0;    // equatorial only
  double dec_deg = 0;   // equatorial only
  double roll_deg = 0;  // both

  static RigPointing Horizontal(double az_deg, double el_deg, double roll_deg);
  static RigPointing Equatorial(double ra_deg, double dec_deg, double roll_deg);
  bool IsHorizontal() const { return frame == Frame::kHorizontal; }
  // Radian forms; the frame must match (InternalError otherwise).
  MountPointing ToMount() const;
  EquatorialPointing ToEquatorial() const;
  // cam_from_enu (horizontal) or cam_from_icrs (equatorial) of a camera with this pointing.
  Eigen::Quaterniond CamFromFrame() const;
  bool operator==(const RigPointing&) const = default;
};

struct RigExposure {
  std::string name;                  // unique; empty for the single-exposure form
  std::string time_utc;              // ISO 8601 UTC as written, e.g. "2016-12-20T15:30:00Z"
  std::optional<RigPointing> mount;  // nominal mount pointing (absent only if every camera
                                     // has its own `pointing`)
  bool operator==(const RigExposure&) const = default;
};

struct RigDistortion {
  double k1 = 0, k2 = 0, k3 = 0;  // radial (camera/intrinsics.h)
  double p1 = 0, p2 = 0;          // tangential
  bool operator==(const RigDistortion&) const = default;
};

struct RigCamera {
  std::string name;                           // unique
  std::map<std::string, std::string> images;  // exposure name -> image path as written,
                                              // relative to the rig file's folder; may be empty
  int width = 0;                              // pixels
  int height = 0;                             // pixels
  double focal_mm = 0;                        // nominal focal length
  double pixel_um = 0;                        // pixel pitch
  std::optional<double> cx_px, cy_px;         // principal point (default image centre)
  // How well cx_px, cy_px are known (1 sigma per axis, pixels; e.g. from a lab calibration):
  // the joint registration holds the principal point to it by a prior. Absent = the register
  // option's default (1 % of the image diagonal: a narrow field then fixes it only weakly).
  std::optional<double> principal_point_sigma_px;
  std::optional<RigDistortion> distortion;    // nominal distortion (default none)
  // The lens's projection ("projection": a name of camera/intrinsics.h's ProjectionName,
  // default perspective) and a circular fisheye's image circle ("image_circle_px", radius).
  Projection projection = Projection::kPerspective;
  std::optional<double> image_circle_px;
  int parity = 1;                             // +1, or -1 for a mirrored image (a hint only)
  // Small mounting offset from the mount frame, [pan_deg, tilt_deg, roll_deg] (MountOffset in
  // camera/pointing.h); absent = aligned with the mount.
  std::optional<std::array<double, 3>> mount_offset_deg;
  // Absolute nominal pointing of this camera, used instead of mount + offset (a camera not on
  // the mount, or one known better than the mount). Exclusive with mount_offset_deg.
  std::optional<RigPointing> pointing;

  // Nominal intrinsics: Intrinsics::FromNominal, then cx/cy, distortion, projection, image
  // circle and parity (fx < 0).
  Intrinsics NominalIntrinsics() const;
  // MountOffset from mount_offset_deg (zero when absent) and its cam_from_mount.
  MountOffset Offset() const;
  Eigen::Quaterniond CamFromMount() const;
  bool operator==(const RigCamera&) const = default;
};

// A camera's nominal attitude in one exposure: cam_from_frame is cam_from_enu for a horizontal
// frame and cam_from_icrs for an equatorial one.
struct RigAttitude {
  RigPointing::Frame frame = RigPointing::Frame::kHorizontal;
  Eigen::Quaterniond cam_from_frame = Eigen::Quaterniond::Identity();
};

struct Rig {
  std::string source_name;         // file name (or label) used in error messages
  std::filesystem::path base_dir;  // image paths are relative to this (the rig file's folder)
  std::string description;         // free text, optional
  RigSite site;
  std::optional<RigWeather> weather;   // absent: no refraction
  std::optional<double> dut1_s;        // UT1 - UTC, seconds, |dut1_s| <= 1
  std::vector<RigExposure> exposures;  // at least one
  std::vector<RigCamera> cameras;      // at least one
  nlohmann::json simulation;           // null when absent; validated by the simulate module

  // True when written as a single `time` + `mount` (one exposure with an empty name).
  bool IsSingleExposure() const { return exposures.size() == 1 && exposures[0].name.empty(); }
  // Lookup by name; throw InputError naming the rig and the name when absent.
  const RigExposure& Exposure(std::string_view name) const;
  const RigCamera& Camera(std::string_view name) const;
  // The camera's image for the exposure, resolved against base_dir; nullopt when none given.
  std::optional<std::filesystem::path> ImagePath(const RigCamera& camera,
                                                 const RigExposure& exposure) const;
  // Nominal attitude: the camera's own `pointing` if it has one, else
  // cam_from_mount * mount_from_frame of the exposure's mount pointing.
  RigAttitude NominalAttitude(const RigCamera& camera, const RigExposure& exposure) const;

  bool operator==(const Rig&) const = default;
};

// The sky module's types for a rig (degrees -> radians). WeatherOf gives pressure 0
// (refraction off) when the rig has no weather; EarthOrientationOf carries dut1_s (0 when
// absent) and no polar motion.
Site SiteOf(const Rig& rig);
Weather WeatherOf(const Rig& rig);
EarthOrientation EarthOrientationOf(const Rig& rig);
UtcTime UtcOf(const RigExposure& exposure);

// Reads and validates a rig file; base_dir is the file's folder, source_name its path.
Rig ReadRigFile(const std::filesystem::path& path);
// Validates a parsed document; source_name prefixes every error message. base_dir is left empty
// (paths then resolve against the current directory) unless given.
Rig ParseRig(const nlohmann::json& document,
             std::string_view source_name,
             const std::filesystem::path& base_dir = {});
// Camera and exposure names become file names (registration outputs, simulated images):
// 1..kMaxRigNameLength characters from A-Z a-z 0-9 '_' '-' '.', not starting with '.' or '-'
// (so no path separator, no "..", no hidden file, nothing a shell or terminal reads specially).
// Throws InputError starting with `where` otherwise. ParseRig checks every name.
inline constexpr size_t kMaxRigNameLength = 64;
void CheckRigName(std::string_view name, const std::string& where);
// The file-name stems of a view ("camera", or "camera_exposure" with named exposures) and of a
// camera pair ("ci_cj[_exposure]"), as register and simulate name their files.
std::string RigViewStem(const Rig& rig, std::string_view camera, std::string_view exposure);
std::string RigPairStem(const Rig& rig,
                        std::string_view camera_i,
                        std::string_view camera_j,
                        std::string_view exposure);
// Adds every image the rig names to `roles` as an input ("image of camera a", with " (exposure
// e1)" when the rig has named exposures), so that no output of the work may replace one
// (util/output_file.h).
void AddRigImageInputs(const Rig& rig, FileRoles& roles);
// Throws InputError when two views, or two camera pairs, of the rig get the same stem
// (camera "a_b" in exposure "c" and "a" in "b_c"): ParseRig calls it, so on every rig it
// accepts the name-to-file mapping is injective and no output replaces another.
void CheckRigFileStems(const Rig& rig);

// The document for a rig (single-exposure form when IsSingleExposure()); ParseRig of it gives
// back an equal Rig (source_name and base_dir aside).
nlohmann::json RigToJson(const Rig& rig);
// Writes RigToJson(rig), indented, atomically; throws InputError when the file cannot be written.
void WriteRigFile(const std::filesystem::path& path, const Rig& rig);

}  // namespace skyreg
