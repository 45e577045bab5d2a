// Scoring and aggregation of the experiment on hand-made outcomes (no simulation, no timing).
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "eval/experiment/experiment.h"
#include "eval/experiment/paper.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/util/error.h"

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

// Issue 21 section 2: no wrong identification at high centroid noise. The paper's Orion field as
// a star list with 1 px of noise per axis (the experiment's star-list mode: truth positions, the
// simulator's identities): a nearest-neighbour re-match named 14 of 3908 stars wrongly over 30
// frames, every one in a catalogue pair 1.6-3.5 px apart; each match must carry its own evidence
// (solve/refine.cc MatchToPrediction), so none is wrong, and the stars it gives up are the pairs'
// only (98.6 % of the stars with a counterpart stay identified; 99.3 % before, with the 14).
TEST(RunIdentifyExperiment, NoWrongIdentificationAtOnePixelCentroidNoise) {
  const Catalog catalog = LoadDefaultCatalog();
  ExperimentOptions o;
  o.frames = 30;
  o.centroid_sigma_px = 1.0;
  o.focal_error = 0.02;
  o.solve.focal_tolerance = 0.04;
  const ExperimentReport r = RunIdentifyExperiment(o, catalog);
  ASSERT_EQ(r.frames.size(), 30u);
  EXPECT_EQ(r.frames_solved, 30);
  EXPECT_EQ(r.frames_false, 0);
  EXPECT_EQ(r.total.wrong, 0) << r.total.identified << " identified";
  EXPECT_GE(r.star_identification_rate, 0.98)
      << r.total.correct << " of " << r.total.with_counterpart;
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

// The paper's own claims, checked on the figures the study computes (not only that its report
// loads): Fig. 5 (a double star is an outlier and removing it leaves the others unchanged),
// Fig. 8 (inter-camera error < 1 px; < 0.25 px without atmosphere and centroid error), and the
// centroid-noise sweep inside the paper's envelope (0.5 px), each frame scored against the
// simulator's truth. The parts that render one 17 Mpx frame or three (about 10 s).
TEST(PaperStudy, FiguresAgreeWithThePaperAndTheTruth) {
  const Catalog catalog = LoadDefaultCatalog();
  PaperOptions o;
  o.frames = 1;
  o.only = {"fig5", "fig8", "centroid"};
  o.out_dir = std::filesystem::temp_directory_path() / ("skyreg_paper_values_" + std::to_string(::getpid()));
  std::filesystem::create_directories(o.out_dir);
  const nlohmann::json out = RunPaperStudy(o, catalog);
  std::filesystem::remove_all(o.out_dir);

  const nlohmann::json& f5 = out.at("fig5");
  EXPECT_TRUE(f5.at("solved_with").get<bool>() && f5.at("solved_without").get<bool>());
  EXPECT_TRUE(f5.at("double_identified").get<bool>());
  EXPECT_TRUE(f5.at("double_flagged").get<bool>()) << "the paper: the double star shows as an outlier";
  EXPECT_LT(f5.at("others_moved_max_px").get<double>(), 0.05) << "the paper: the others are unchanged";
  EXPECT_LE(f5.at("double_residual_rank_without").get<int>(), 5) << "without rejection the blend is among the worst";
  EXPECT_NEAR(f5.at("focal_with_mm").get<double>(), 393.02, 0.05);  // the simulator's true focal length

  const nlohmann::json& f8 = out.at("fig8");
  ASSERT_EQ(f8.at("pairs").size(), 3u);
  for (const nlohmann::json& p : f8.at("pairs")) {
    EXPECT_GE(p.at("stars").get<int>(), 50);
    EXPECT_LT(p.at("max_px").get<double>(), 1.0) << "the paper: < 1 px between cameras";
    EXPECT_LT(p.at("rms_px").get<double>(), 0.1);  // the simulated centroid noise is ~0.02 px
    EXPECT_LT(p.at("image_rotation_error_arcsec").get<double>(), 1.0);  // against the truth
  }
  for (const nlohmann::json& p : f8.at("exact").at("pairs")) {
    EXPECT_LT(p.at("max_px").get<double>(), 0.25) << "the paper: < 0.25 px without atmosphere and centroid error";
  }

  ASSERT_EQ(out.at("sweeps").size(), 1u);
  const nlohmann::json& sweep = out.at("sweeps")[0];
  ASSERT_EQ(sweep.at("name"), "centroid");
  for (const nlohmann::json& step : sweep.at("steps")) {
    const double sigma_px = step.at("x").get<double>();
    if (sigma_px > 0.5) continue;  // the paper's envelope: centroid error ~0.5 px
    EXPECT_EQ(step.at("frame_identification_rate").get<double>(), 1.0) << "sigma " << sigma_px;
    EXPECT_EQ(step.at("false_frames").get<int>(), 0) << "sigma " << sigma_px;
    EXPECT_EQ(step.at("stars_wrong").get<int>(), 0) << "sigma " << sigma_px;
    // The solved camera against the true one: better than one star's noise (many stars average).
    EXPECT_LT(step.at("mapping_rms_px").get<double>(), sigma_px) << "sigma " << sigma_px;
  }
  EXPECT_GE(sweep.at("skyreg_envelope_end").get<double>(), 0.5);
  for (const nlohmann::json& row : out.at("headline")) {
    EXPECT_TRUE(row.at("agrees").get<bool>()) << row.dump();
  }
}

TEST(PaperStudy, OnlyNamesAPartOfTheTable) {
  const std::vector<std::string> parts = PaperParts();
  EXPECT_EQ(parts.size(), 12u);
  EXPECT_EQ(parts.front(), "fig5");
  EXPECT_EQ(parts.back(), "distortion");
  PaperOptions o;
  o.out_dir = "x";
  o.only = {"fig9"};
  try {
    o.Check();
    ADD_FAILURE() << "fig9 accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fig5 fig6 fig7 fig8 mount focal centroid stars doubles hot cloud distortion"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace skyreg::experiment
