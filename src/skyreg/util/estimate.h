// skyreg/util/estimate.h: a solved number with its 1-sigma uncertainty, the one estimate type
// of every module that reports fitted values (calibrate's CalibrationUncertainty, register's
// RegisteredCamera).
#pragma once

#include <limits>

namespace skyreg {

// value and sigma share the unit named by the field that holds the Estimate (`focal_mm`,
// `pan_deg`, ...). sigma = 0 when the number was held fixed, NaN when no covariance is
// available; value NaN when the number was never computed.
struct Estimate {
  double value = std::numeric_limits<double>::quiet_NaN();
  double sigma = std::numeric_limits<double>::quiet_NaN();
  bool solved = false;  // a free parameter of the fit (or derived from free ones)
};

}  // namespace skyreg
