// skyreg/util/units.h: angle-unit constants and small angle helpers.
// Inside the code angles are radians; names carry the unit wherever a type does not.
#pragma once

#include <cmath>
#include <numbers>

namespace skyreg {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kTwoPi = 2.0 * std::numbers::pi;
inline constexpr double kDegToRad = std::numbers::pi / 180.0;
inline constexpr double kRadToDeg = 180.0 / std::numbers::pi;
inline constexpr double kArcsecToRad = kDegToRad / 3600.0;
inline constexpr double kRadToArcsec = 1.0 / kArcsecToRad;
inline constexpr double kMasToRad = kArcsecToRad / 1000.0;
inline constexpr double kRadToMas = 1.0 / kMasToRad;

// Wraps an angle into [0, 2 pi).
inline double WrapTwoPi(double angle_rad) {
  double a = std::fmod(angle_rad, kTwoPi);
  if (a < 0) a += kTwoPi;
  return a >= kTwoPi ? 0.0 : a;
}

// Wraps an angle into [-pi, pi).
inline double WrapPi(double angle_rad) {
  double a = WrapTwoPi(angle_rad + kPi) - kPi;
  return a;
}

}  // namespace skyreg
