// skyreg/calibrate/wcs_internal.h: wcslib helpers of the WCS fit (internal header of calibrate).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace skyreg::calibrate_internal {

// Intermediate world coordinates (x, y), degrees, of sky positions (ra, dec in degrees) in the
// FITS projection `projection` (wcslib's three-letter code: "TAN", "ARC", "ZEA", "STG", "SIN")
// with reference point (crval_ra_deg, crval_dec_deg) and the default LONPOLE (wcslib's wcss2p
// with CRPIX 0, unit CD). NaN where wcslib cannot project (behind TAN's tangent plane, SIN's
// far hemisphere). `pv2`: ZPN's PV2_m coefficients (WcsSolution::pv2).
std::vector<Eigen::Vector2d> ProjectIntermediate(const std::string& projection,
                                                 double crval_ra_deg,
                                                 double crval_dec_deg,
                                                 const std::vector<Eigen::Vector2d>& radec_deg,
                                                 const std::vector<double>& pv2 = {});

}  // namespace skyreg::calibrate_internal
