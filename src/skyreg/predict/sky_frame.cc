#include "skyreg/predict/sky_frame.h"

namespace skyreg {

Eigen::Vector3d SkyFrame::StarDir(const Star& star) const {
  if (observed_) return observed_->ObservedDirInEnu(star);
  if (std::isfinite(epoch_jyear_) && star.epoch_jyear != epoch_jyear_ &&
      (star.has_proper_motion || star.has_parallax)) {
    const Star moved = PropagateStar(star, epoch_jyear_);
    return IcrsFromRaDec(moved.ra_rad, moved.dec_rad);
  }
  return IcrsFromRaDec(star.ra_rad, star.dec_rad);
}

RaDec SkyFrame::ToIcrs(const Eigen::Vector3d& dir_in_world) const {
  if (!observed_) return RaDecFromIcrs(dir_in_world.normalized());
  const AzEl az_el = AzElFromEnu(dir_in_world.normalized());
  return observed_->ObservedToIcrs(az_el.az_rad, az_el.el_rad);
}

Eigen::Vector3d SkyFrame::FromIcrs(double ra_rad, double dec_rad) const {
  if (!observed_) return IcrsFromRaDec(ra_rad, dec_rad);
  const AzEl az_el = observed_->IcrsToObserved(ra_rad, dec_rad);
  return EnuFromAzEl(az_el.az_rad, az_el.el_rad);
}

}  // namespace skyreg
