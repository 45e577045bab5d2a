// skyreg/bench/blind_selftest.h: blind identification of simulated star lists and of random
// star fields through a pattern index (`skyreg index selftest`, and the star-list figure of
// `skyreg bench blind`).
//
// Sky fields: a random attitude (uniform on SO(3)), a field log-uniform in
// [fov_min_deg, fov_max_deg] across the longer side of a width x height image, k1 uniform in
// [-k1_max, k1_max] for fields wider than 30 deg (0 below), either parity; the star list is the
// `stars` brightest catalogue stars in the image with mag_scatter of scatter in their order and
// centroid_sigma_px of centroid noise, projected by testing/blind_synthetic.h's own pinhole
// (written apart from the blind module). A field is identified right when the solved rotation
// is within 5 pixels' angle of the truth and the parity is right, WRONG otherwise.
// Random fields: random_min_stars..random_max_stars (10-59) stars uniform over the image; any
// identification is FALSE.
// Times are BlindResult::elapsed_ms (in process, one thread).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "skyreg/blind/blind.h"
#include "skyreg/blind/pattern_index.h"
#include "skyreg/catalog/catalog.h"

namespace skyreg::bench {

struct BlindSelftestOptions {
  int fields = 200;          // simulated sky fields
  int random_fields = 1000;  // random star fields (false-positive test)
  int random_min_stars = 10;  // stars in a random field, uniform in [min, max]
  int random_max_stars = 59;
  double fov_min_deg = 8;    // smallest simulated field, longer side
  double fov_max_deg = 60;   // largest
  double k1_max = 0.05;      // |k1| at most, for fields wider than 30 deg
  int width_px = 1600;
  int height_px = 1200;
  int stars = 40;                   // brightest catalogue stars in a sky field's list
  double mag_scatter = 0.3;         // magnitude noise on the brightness order
  double centroid_sigma_px = 0.3;   // centroid noise per axis
  uint64_t seed = 1;
  BlindOptions blind;  // passed to IdentifyBlind
  // Throws InputError naming the field when a value is out of range.
  void Check() const;
};

// One field's outcome.
struct BlindSelftestField {
  bool random = false;  // a random field (no truth)
  int index = 0;        // within its kind
  double fov_deg = 0, k1 = 0;
  int parity = 1;
  int stars = 0;
  bool identified = false;
  bool wrong = false;      // identified but wrong (sky) / identified at all (random: FALSE)
  double error_arcsec = 0; // rotation error of an identified sky field
  double error_px = 0;     // its largest pixel error at the centre and the corners (> 5: wrong)
  double ms = 0;
  std::string report;  // BlindResult::BriefReport()
};

struct BlindSelftestResult {
  std::vector<BlindSelftestField> fields;  // sky fields, then random fields
  int sky_fields = 0, identified = 0, wrong = 0;
  int random_fields = 0, false_random = 0;
  long random_tight_gate_tests = 0;  // hypotheses of the random fields that took chance.h item 4
  std::vector<double> ms_identified, ms_sky, ms_random;  // per field, in run order
  bool Clean() const { return wrong == 0 && false_random == 0; }
};

BlindSelftestResult RunBlindSelftest(const Catalog& catalog, const PatternIndex& index,
                                     const BlindSelftestOptions& options);

}  // namespace skyreg::bench
