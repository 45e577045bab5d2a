// skyreg/bench/blind_selftest.cc: see blind_selftest.h.
#include "eval/bench/blind_selftest.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "eval/testing/blind_synthetic.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::bench {

void BlindSelftestOptions::Check() const {
  SKYREG_REQUIRE(fields >= 0 && random_fields >= 0,
                 "selftest: --fields and --random-fields must be >= 0");
  SKYREG_REQUIRE(random_min_stars >= 4 && random_max_stars >= random_min_stars && random_max_stars <= 100000,
                 "selftest: random field stars must satisfy 4 <= min <= max <= 100000, got "
                     << random_min_stars << ".." << random_max_stars);
  SKYREG_REQUIRE(fov_min_deg > 0 && fov_max_deg >= fov_min_deg && fov_max_deg < 180,
                 "selftest: need 0 < fov_min_deg <= fov_max_deg < 180, got " << fov_min_deg << " and "
                                                                              << fov_max_deg);
  SKYREG_REQUIRE(k1_max >= 0 && k1_max <= 0.5, "selftest: k1_max must be in [0, 0.5], got " << k1_max);
  SKYREG_REQUIRE(width_px >= 16 && height_px >= 16, "selftest: image of at least 16 x 16 px");
  SKYREG_REQUIRE(stars >= 4, "selftest: at least 4 stars per field, got " << stars);
  SKYREG_REQUIRE(mag_scatter >= 0 && centroid_sigma_px >= 0, "selftest: scatter must be >= 0");
}

BlindSelftestResult RunBlindSelftest(const Catalog& catalog, const PatternIndex& index,
                                     const BlindSelftestOptions& o) {
  o.Check();
  BlindSelftestResult out;
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  for (int i = 0; i < o.fields; ++i) {
    blind_test::FieldSpec spec;
    spec.width = o.width_px;
    spec.height = o.height_px;
    spec.fov_deg = o.fov_min_deg * std::pow(o.fov_max_deg / o.fov_min_deg, uni(rng));
    spec.k1 = spec.fov_deg > 30 ? o.k1_max * (2 * uni(rng) - 1) : 0.0;
    spec.parity = uni(rng) < 0.5 ? 1 : -1;
    spec.stars = o.stars;
    spec.mag_scatter = o.mag_scatter;
    spec.centroid_sigma_px = o.centroid_sigma_px;
    const blind_test::TrueField truth = blind_test::MakeTrueField(catalog, spec, rng);
    const BlindResult r = IdentifyBlind(truth.uv, spec.width, spec.height, index, catalog, o.blind);
    BlindSelftestField f;
    f.index = i;
    f.fov_deg = spec.fov_deg;
    f.k1 = spec.k1;
    f.parity = spec.parity;
    f.stars = static_cast<int>(truth.uv.size());
    f.identified = r.identified;
    f.ms = r.elapsed_ms;
    f.report = r.BriefReport();
    ++out.sky_fields;
    out.ms_sky.push_back(r.elapsed_ms);
    if (r.identified) {
      f.error_arcsec = r.cam_from_icrs.angularDistance(truth.cam_from_icrs) * kRadToArcsec;
      // Right within 5 pixels at the centre and the corners: a right solution is within a
      // fraction of a pixel of the 0.3 px centroid noise; a wrong one is a whole field or more
      // away. (Not the rotation's angle in pixels: in a 1 deg field the roll's uncertainty, a
      // few 1e-5 rad, is 10-60 arcsec, while it moves the corners by a fraction of a pixel.)
      const double cx = 0.5 * (spec.width - 1), cy = 0.5 * (spec.height - 1);
      const double points[5][2] = {{cx, cy}, {0, 0}, {spec.width - 1.0, 0}, {0, spec.height - 1.0},
                                   {spec.width - 1.0, spec.height - 1.0}};
      f.error_px = 0;
      for (const auto& p : points) {
        const Eigen::Vector3d d =
            Eigen::Vector3d(truth.parity * (p[0] - cx) / truth.focal_px, (p[1] - cy) / truth.focal_px, 1.0)
                .normalized();
        const Eigen::Vector3d moved = r.cam_from_icrs * (truth.cam_from_icrs.conjugate() * d);
        f.error_px = std::max(f.error_px, std::atan2(d.cross(moved).norm(), d.dot(moved)) * truth.focal_px);
      }
      f.wrong = f.error_px > 5 || r.parity != truth.parity;
      if (f.wrong) {
        ++out.wrong;
      } else {
        ++out.identified;
        out.ms_identified.push_back(r.elapsed_ms);
      }
    }
    out.fields.push_back(std::move(f));
  }
  for (int i = 0; i < o.random_fields; ++i) {
    const int span = o.random_max_stars - o.random_min_stars + 1;
    const int n = o.random_min_stars + std::min(span - 1, static_cast<int>(uni(rng) * span));
    std::vector<Eigen::Vector2d> uv;
    for (int k = 0; k < n; ++k) uv.push_back({uni(rng) * (o.width_px - 1), uni(rng) * (o.height_px - 1)});
    const BlindResult r = IdentifyBlind(uv, o.width_px, o.height_px, index, catalog, o.blind);
    BlindSelftestField f;
    f.random = true;
    f.index = i;
    f.stars = n;
    f.identified = f.wrong = r.identified;
    f.ms = r.elapsed_ms;
    f.report = r.BriefReport();
    ++out.random_fields;
    out.false_random += r.identified;
    out.random_tight_gate_tests += r.tight_gate_tests;
    out.ms_random.push_back(r.elapsed_ms);
    out.fields.push_back(std::move(f));
  }
  return out;
}

}  // namespace skyreg::bench
