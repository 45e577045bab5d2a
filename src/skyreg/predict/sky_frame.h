// skyreg/predict/sky_frame.h: the frame a camera attitude is expressed in ("world").
//
// Two worlds (docs/conventions.md):
//  - horizontal: the observer's East-North-Up frame at a site and instant. Star directions are
//    OBSERVED places through the full ERFA sky model (ObservedFrame: space motion, aberration,
//    deflection, precession-nutation, Earth rotation, refraction). Needs a site and a time; the
//    attitude is cam_from_enu and the mount's az/el/roll follow from it. The paper's frame.
//  - icrs: astrometric ICRS at the observation epoch. Star directions are catalogue places
//    carried by space motion to the epoch when it is known (the catalogue's own epoch
//    otherwise). Needs neither site nor time; the attitude is cam_from_icrs. Aberration
//    (<= 20.5 arcsec, nearly uniform over a field), refraction and their differential parts are
//    not modelled: a rigid rotation absorbs the common part and the camera's focal length and
//    distortion the rest, so the solved camera maps pixels to astrometric places — exactly what
//    a FITS WCS states. Used for blind solving and for RA/Dec hints without a site.
// Both are right-handed orthonormal frames; the solver is the same in either.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <optional>
#include <string_view>

#include "skyreg/catalog/star.h"
#include "skyreg/sky/observed.h"

namespace skyreg {

class SkyFrame {
 public:
  // The horizontal (ENU) world of `observed`.
  explicit SkyFrame(const ObservedFrame& observed) : observed_(observed) {}
  // The astrometric ICRS world; catalogue places carried to epoch_jyear (NaN: as stored).
  static SkyFrame Icrs(double epoch_jyear = std::numeric_limits<double>::quiet_NaN()) {
    SkyFrame frame;
    frame.epoch_jyear_ = epoch_jyear;
    return frame;
  }

  bool horizontal() const { return observed_.has_value(); }
  // The ERFA frame of a horizontal world, nullptr for ICRS.
  const ObservedFrame* observed() const { return observed_ ? &*observed_ : nullptr; }
  // "enu" or "icrs" (the JSON's name of the world frame).
  std::string_view name() const { return horizontal() ? "enu" : "icrs"; }
  // Julian epoch of the star places (NaN: the catalogue's own for an ICRS world without time).
  double epoch_jyear() const { return observed_ ? observed_->epoch_jyear() : epoch_jyear_; }

  // Unit direction of a catalogue star in this world.
  Eigen::Vector3d StarDir(const Star& star) const;
  // Astrometric ICRS of a direction in this world (refraction removed in the horizontal one).
  RaDec ToIcrs(const Eigen::Vector3d& dir_in_world) const;
  // Unit direction in this world of an astrometric ICRS place.
  Eigen::Vector3d FromIcrs(double ra_rad, double dec_rad) const;

 private:
  SkyFrame() = default;
  std::optional<ObservedFrame> observed_;
  double epoch_jyear_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace skyreg
