// skyreg/night/sky_obstruction.h: the sky mask a fixed camera's night teaches (issue 20
// section 1: what lies behind trees and buildings, or below the horizon, masked from the
// detections, not fitted; detect/sky_mask.h applies a mask).
//
// During a night the stars cross the whole frame of a fixed camera. Where trees or a roof
// stand, stars bright enough to be found everywhere else are predicted, night after night, and
// never found. LearnSkyObstruction takes a calibrated night (night.h: the joint model and each
// solved frame's attitude and identified stars) and:
//  1. predicts every catalogue star in every solved frame through that frame's joint model
//     (predict/ PredictStarMap, the full ERFA sky model at the frame's time), above the
//     astronomical horizon and inside the image (and its image circle);
//  2. takes the limiting magnitude from the stars above 30 deg elevation (where few obstacles
//     stand; all of them when fewer than 50 are there): the faintest 0.5-mag bin, walking from
//     the bright end, in which at least half of the predicted stars were identified;
//  3. counts, per cell of cell_px x cell_px pixels, the predicted stars of that magnitude or
//     brighter (over all frames) and those identified;
//  4. compares each cell with the cells at its elevation (5 deg bands; the band's rate is pooled
//     over its judged cells at or above the band's median rate, so that obstacles covering much
//     of a band do not lower what is expected there, and extinction and vignetting, which lower a
//     whole band, do not mark it): a cell of at least min_predicted stars is obstructed when it
//     found at most a fifth of the band's rate and finding so few is improbable at the band's
//     rate, P(X <= found | Binomial(n, rate)) < max_chance_probability (util/binomial.h's
//     binomial tail, the one home of it, which identify/chance.h's test uses); then a cell
//     with too few stars to judge, none found, with at least 3 obstructed neighbours of 8, is
//     the same obstacle's (two sweeps);
//  5. masks, besides, the cells whose centre ray looks below the astronomical horizon.
// Cells with too few predicted stars are left as sky (not judged). The result's mask has the
// frame's size (detect/sky_mask.h): 0 in the obstructed and below-horizon cells.
// Failure: a night that did not succeed gives learned = false and the reason; bad options
// throw InputError.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/sky_mask.h"
#include "skyreg/night/night.h"

namespace skyreg {

struct SkyObstructionOptions {
  int cell_px = 0;                      // 0 = the frame's short side / 32 (at least 8)
  int min_predicted = 8;                // stars predicted in a cell (all frames) to judge it
  double max_chance_probability = 1e-4;  // of finding so few at the band's rate
  void Check() const;                   // throws InputError naming the field
};

struct SkyObstruction {
  bool learned = false;
  std::string message;  // what was learned, or why not
  int cell_px = 0;
  int cells_x = 0, cells_y = 0;
  double limit_mag = 0;        // the stars counted: this magnitude or brighter
  long long predicted = 0;     // predicted stars counted (all frames)
  long long identified = 0;    // of which identified
  int cells_judged = 0;        // cells with >= min_predicted stars
  int cells_obstructed = 0;    // judged and obstructed
  int cells_filled = 0;        // not judged (too few stars), none found, among obstructed neighbours
  int cells_below_horizon = 0; // centre ray below the astronomical horizon
  // Per cell (row-major, cells_y x cells_x): stars predicted and identified (all frames), and
  // the state: 0 sky (judged clear, or not judged), 1 obstructed, 2 below the horizon.
  std::vector<int> cell_predicted, cell_identified;
  std::vector<uint8_t> cell_state;
  SkyMask mask;                // the frame's size; 0 = obstructed or below the horizon
};

SkyObstruction LearnSkyObstruction(const NightResult& night,
                                   const Catalog& catalog,
                                   const SkyObstructionOptions& options = {});

}  // namespace skyreg
