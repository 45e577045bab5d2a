// skyreg/bench/score.h: scoring a tool's answer against the truth, and summary statistics.
//
// Blind verdicts (`skyreg bench blind`): a tool that reports a solution is "solved" when the
// sky position its WCS gives the image centre is within max_centre_offset_fraction of the field
// (the longer side's angle) of the true centre, "false" beyond it; a tool that reports none is
// "not solved". 0.1 of the field: a right solution is within a few pixels of the truth (1e-3 of
// the field or better), and a reference that is itself a peer's answer (real images) is good to
// about a pixel in the middle of the field (../shared/data README), while a wrong match lands
// a large fraction of a field or tens of degrees away: the threshold sits two decades from
// either, and a solution that misplaces the centre by a tenth of the field is of no use.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/sky/observed.h"

namespace skyreg::bench {

enum class Verdict { kSolved, kNotSolved, kFalse };
const char* VerdictName(Verdict v);  // "solved", "not", "FALSE"

struct VerdictOptions {
  // Largest centre offset of a right solution, as a fraction of the field (see the header).
  double max_centre_offset_fraction = 0.1;
  void Check() const;  // throws InputError naming the field
};

struct BlindScore {
  Verdict verdict = Verdict::kNotSolved;
  double centre_offset_deg = -1;  // -1 when not solved
};

// The verdict of one answer: `solved_centre` is where the tool's WCS puts the image centre
// (empty: the tool reported no solution); `truth_centre` the true (or reference) centre;
// `field_deg` the field across the longer image side.
BlindScore ScoreBlind(const std::optional<RaDec>& solved_centre, const RaDec& truth_centre,
                      double field_deg, const VerdictOptions& options = {});

// Angle between two ICRS directions, degrees.
double SeparationDeg(const RaDec& a, const RaDec& b);

// numpy's median (util/median.h: the mean of the two middle values of an even count); 0 for
// none. Until 2026-12-23 the benchmarks reported the upper median (v[n/2]).
double Median(const std::vector<double>& v);
// The q-quantile by nearest rank (q in [0, 1]; 0 for none): v[round(q (n - 1))].
double Percentile(std::vector<double> v, double q);

// For each truth point, the index of the nearest found point within `radius_px` (or -1), by a
// cell hash over a width x height frame.
std::vector<int> MatchNearest(const std::vector<Eigen::Vector2d>& truth,
                              const std::vector<Eigen::Vector2d>& found, int width, int height,
                              double radius_px);

}  // namespace skyreg::bench
