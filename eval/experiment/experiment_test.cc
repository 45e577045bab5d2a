// Scoring and aggregation of the experiment on hand-made outcomes (no simulation, no timing).
#include <gtest/gtest.h>

#include <cmath>

#include "eval/experiment/experiment.h"
#include "eval/experiment/paper.h"
#include "skyreg/catalog/catalog.h"

namespace skyreg::experiment {
namespace {

SolvedStar Solved(int detection, const std::string& id, bool outlier = false) {
  SolvedStar s;
  s.detection_index = detection;
  s.id = id;
  s.outlier = outlier;
  return s;
}

TEST(ScoreIdentifications, CountsCorrectWrongAndOutliers) {
  // Detections 0, 1, 3, 4 have catalogue counterparts; detection 2 is a random point.
  const std::vector<std::string> truth = {"A", "B", "", "C", "D"};
  const std::vector<SolvedStar> solved = {
      Solved(0, "A"),        // correct
      Solved(1, "X"),        // wrong id
      Solved(2, "Y"),        // identified a detection with no counterpart: wrong
      Solved(3, "C", true),  // correct, then rejected by the calibration
  };                         // detection 4 not identified
  const IdentificationScore s = ScoreIdentifications(truth, solved);
  EXPECT_EQ(s.detections, 5);
  EXPECT_EQ(s.with_counterpart, 4);
  EXPECT_EQ(s.identified, 4);
  EXPECT_EQ(s.correct, 2);
  EXPECT_EQ(s.wrong, 2);
  EXPECT_EQ(s.outliers, 1);
}

TEST(ScoreIdentifications, RandomFieldHasNoCounterparts) {
  const std::vector<std::string> truth(4, "");
  const IdentificationScore s = ScoreIdentifications(truth, {});
  EXPECT_EQ(s.with_counterpart, 0);
  EXPECT_EQ(s.identified, 0);
}

TEST(CompareMaps, RmsAndMaxOverCommonIds) {
  const std::vector<std::pair<std::string, Eigen::Vector2d>> truth = {
      {"A", {0, 0}}, {"B", {10, 10}}, {"C", {5, 5}}};
  // A is off by a 3-4-5 triangle, B exact, C missing from the solved map.
  const std::vector<std::pair<std::string, Eigen::Vector2d>> solved = {{"A", {3, 4}}, {"B", {10, 10}}};
  const MappingError m = CompareMaps(truth, solved);
  EXPECT_EQ(m.stars, 2);
  EXPECT_DOUBLE_EQ(m.max_px, 5.0);
  EXPECT_DOUBLE_EQ(m.rms_px, std::sqrt(25.0 / 2));  // sqrt((25 + 0) / 2)
}

TEST(Aggregate, RatesHonestyAndRatioFromKnownFrames) {
  ExperimentReport r;
  FrameOutcome a;  // solved, calibrated: 99 of 100 correct, f error +1 sigma
  a.solved = a.calibrated = true;
  a.score = {100, 100, 99, 99, 0, 0};
  a.focal_true_mm = 400;
  a.focal_mm = 400.1;
  a.focal_sigma_mm = 0.1;
  a.fit_stars = 10;
  a.reprojection_rms_px = 0.1;
  a.injected_rms_px = 0.1;
  a.mapping = {10, 0.02, 0.05};
  a.timings.identify_ms = 1;
  FrameOutcome b = a;  // f error -3 sigma, re-projection twice the injected
  b.score = {100, 100, 101, 99, 2, 0};
  b.focal_mm = 399.85;
  b.focal_sigma_mm = 0.05;
  b.fit_stars = 30;
  b.reprojection_rms_px = 0.2;
  b.timings.identify_ms = 3;
  FrameOutcome c;  // not solved
  c.score = {50, 50, 0, 0, 0, 0};
  c.timings.identify_ms = 10;
  FrameOutcome d = a;  // solved but false: excluded from the calibration figures
  d.false_frame = true;
  d.score = {50, 50, 50, 0, 50, 0};
  d.focal_mm = 300;
  d.timings.identify_ms = 2;
  r.frames = {a, b, c, d};
  Aggregate(&r);
  EXPECT_EQ(r.frames_solved, 3);
  EXPECT_EQ(r.frames_false, 1);
  EXPECT_EQ(r.frames_calibrated, 2);
  EXPECT_DOUBLE_EQ(r.star_identification_rate, 198.0 / 300.0);
  EXPECT_DOUBLE_EQ(r.false_identification_fraction, 52.0 / 250.0);
  EXPECT_DOUBLE_EQ(r.frame_identification_rate, 2.0 / 4.0);
  // z = +1 and -3: RMS sqrt((1 + 9) / 2) = sqrt(5). Tolerance: rounding of 400.1 - 400 etc.
  EXPECT_NEAR(r.focal_honesty_rms, std::sqrt(5.0), 1e-9);
  // sqrt((0.01 * 10 + 0.04 * 30) / (0.01 * 40)) = sqrt(3.25); worst frame ratio 2.
  EXPECT_NEAR(r.reprojection_ratio, std::sqrt(3.25), 1e-12);
  EXPECT_NEAR(r.reprojection_ratio_max, 2.0, 1e-12);
  // Focal errors +0.025 % and -0.0375 %: RMS sqrt((0.025^2 + 0.0375^2) / 2).
  EXPECT_NEAR(r.focal_error_pct_rms, std::sqrt((0.025 * 0.025 + 0.0375 * 0.0375) / 2), 1e-9);
  EXPECT_NEAR(r.mapping_rms_px, 0.02, 1e-12);
  // Median of 1, 3, 10, 2 = (2 + 3) / 2.
  EXPECT_DOUBLE_EQ(r.median_identify_ms, 2.5);
}

// The knobs `skyreg experiment paper` uses, on one pooled rendered image of cloudy-doubles
// (3000 x 2000 px, true focal length 198.7 mm; truth from the simulator).
TEST(RunIdentifyExperiment, PooledImageSignedFocalErrorAndStarLimit) {
  const Catalog catalog = LoadDefaultCatalog();
  ExperimentOptions o;
  o.scenario = "cloudy-doubles";
  o.mode = FrameMode::kRender;
  o.frames = 4;
  o.render_pool = 1;
  o.mount_error_deg = 0.01;
  o.focal_error = 0.03;
  o.focal_error_signed = true;
  o.solve.focal_tolerance = 0.05;
  o.max_detections = 12;
  const ExperimentReport r = RunIdentifyExperiment(o, catalog);
  ASSERT_EQ(r.frames.size(), 4u);
  for (const FrameOutcome& f : r.frames) {
    // The prior is exactly f_true (1 +- 3 %), alternating (1e-9 mm: rounding only).
    EXPECT_NEAR(f.focal_prior_mm, 198.7 * (f.index % 2 == 0 ? 1.03 : 0.97), 1e-9);
    // Only the 12 brightest detections are kept.
    EXPECT_EQ(f.score.detections, 12);
    // 12 bright stars with a 0.01 deg pointing error: identified, with the true quad.
    EXPECT_TRUE(f.solved && !f.false_frame) << f.reason;
    EXPECT_TRUE(f.quad_correct);
    EXPECT_EQ(f.score.wrong, 0);
  }
  // One pooled image: every frame sees the same detections, so the same stars are correct.
  EXPECT_EQ(r.frames[0].score.correct, r.frames[2].score.correct);
  EXPECT_EQ(r.quad_identification_rate, 1.0);
}

TEST(PaperFrameCounts, ScaleFromN) {
  const PaperFrameCounts quick = FrameCountsFor(2), full = FrameCountsFor(100);
  EXPECT_EQ(quick.fig6, 2);
  EXPECT_EQ(quick.pool, 2);
  EXPECT_EQ(quick.renders, 1);
  EXPECT_EQ(full.fig6, 100);  // the issue asks for >= 100 rendered frames per Fig. 6 reading
  EXPECT_EQ(full.pool, 10);
  EXPECT_EQ(full.solves, 10);
  EXPECT_EQ(full.renders, 2);
}

}  // namespace
}  // namespace skyreg::experiment
