// Stages 1-2 of a solve (stages.h): the observed field, the world, and the reference
// magnitude limit both candidate sources and the refinement use.
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>
#include <vector>

#include "skyreg/solve/solve.h"

namespace skyreg {

size_t ReferenceKeep(int n_detected, double factor) {
  return std::max(kMinReferenceStars, static_cast<size_t>(std::ceil(factor * n_detected)));
}

double ReferenceMagLimit(const PredictedMap& map, int n_detected, double factor) {
  const double inf = std::numeric_limits<double>::infinity();
  if (!(factor > 0) || n_detected <= 0) return inf;
  std::vector<double> mags;
  for (const PredictedStar& p : map.stars) {
    if (p.in_image) mags.push_back(p.mag);
  }
  const size_t keep = ReferenceKeep(n_detected, factor);
  if (mags.size() <= keep) return inf;
  std::nth_element(mags.begin(), mags.begin() + (keep - 1), mags.end());
  return mags[keep - 1];
}

void LimitPredictedMap(double mag_max, PredictedMap* map) {
  if (!std::isfinite(mag_max)) return;
  std::vector<PredictedStar> kept;
  size_t in_image = 0;
  for (PredictedStar& p : map->stars) {
    if (p.mag > mag_max) continue;
    in_image += p.in_image;
    kept.push_back(std::move(p));
  }
  map->stars = std::move(kept);
  map->summary.kept = map->stars.size();
  map->summary.in_image = in_image;
}

double WholeCatalogueMagLimit(double faintest_mag, const std::function<PredictedMap(double mag_max)>& predict,
                              int n_detected, double factor, PredictedMap* map) {
  constexpr double kFirstTrialMag = 4.0, kTrialStepMag = 1.0;
  const size_t keep = ReferenceKeep(n_detected, factor);
  for (double trial = kFirstTrialMag;; trial += kTrialStepMag) {
    const bool whole = trial >= faintest_mag;
    PredictedMap trial_map = predict(whole ? std::numeric_limits<double>::infinity() : trial);
    if (!whole && trial_map.summary.in_image <= keep) continue;
    const double limit = ReferenceMagLimit(trial_map, n_detected, factor);
    if (map != nullptr) {
      // No limit (a factor of 0, no detections): the whole map.
      if (!std::isfinite(limit) && !whole) trial_map = predict(std::numeric_limits<double>::infinity());
      LimitPredictedMap(limit, &trial_map);
      *map = std::move(trial_map);
    }
    return limit;
  }
}

SolveHints WithAssumedWeather(const SolveHints& hints, RefractionEstimate* estimate) {
  SolveHints out = hints;
  *estimate = RefractionEstimate{};
  estimate->weather_source = hints.weather_source;
  if (!hints.weather_source.empty() || !hints.site || !hints.time) return out;
  out.weather = StandardAtmosphere(hints.site->height_m);
  std::ostringstream source;
  source.setf(std::ios::fixed);
  source.precision(1);
  source << "standard atmosphere at " << hints.site->height_m << " m (" << out.weather.pressure_hpa
         << " hPa, " << out.weather.temperature_c << " C): no weather given";
  out.weather_source = source.str();
  estimate->weather_source = out.weather_source;
  estimate->assumed = true;
  estimate->assumed_weather = out.weather;
  estimate->scale_sigma = kStandardAtmosphereSigma;
  return out;
}

SkyFrame ChooseWorld(const SolveHints& hints) {
  if (hints.site && hints.time) {
    return SkyFrame(ObservedFrame(*hints.site, *hints.time, hints.weather, hints.earth_orientation));
  }
  return SkyFrame::Icrs(hints.time ? JulianEpochTt(*hints.time)
                                   : std::numeric_limits<double>::quiet_NaN());
}

Eigen::Quaterniond CamFromWorldFromIcrs(const SkyFrame& world,
                                        const Eigen::Quaterniond& cam_from_icrs,
                                        double ra_rad,
                                        double dec_rad,
                                        double radius_rad) {
  if (!world.horizontal()) return cam_from_icrs;
  const LocalRotation local = world.observed()->EnuFromIcrsRotationNear(ra_rad, dec_rad, radius_rad);
  return (cam_from_icrs * Eigen::Quaterniond(local.enu_from_icrs).conjugate()).normalized();
}

void ApplyImageCircle(const ObservedField& field, Intrinsics* intrinsics) {
  if (field.detection == nullptr || !field.detection->image_circle) return;
  intrinsics->image_circle_px = field.detection->image_circle->RadiusAbout(intrinsics->cx, intrinsics->cy);
}

ObservedField SelectObservedField(const DetectionResult& detection,
                                  int width,
                                  int height,
                                  const SolveOptions& options) {
  ObservedField field;
  field.detection = &detection;
  field.width = width;
  field.height = height;
  field.usable.assign(detection.stars.size(), 0);
  for (size_t i = 0; i < detection.stars.size(); ++i) {
    const DetectedStar& d = detection.stars[i];
    field.usable[i] = (d.flags & options.exclude_flags) == 0;
    if (!field.usable[i]) continue;
    if (options.max_observed_stars > 0 &&
        static_cast<int>(field.observed.size()) >= options.max_observed_stars) {
      continue;
    }
    field.observed.push_back(ObservedStar{Eigen::Vector2d(d.u_px, d.v_px), d.flux_adu});
    field.observed_to_detection.push_back(static_cast<int>(i));
  }
  return field;
}

}  // namespace skyreg
