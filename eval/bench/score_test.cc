// Tests of the benchmark scoring: verdicts from known centre offsets, and a WCS written with a
// known pointing error read back by astropy (the benchmarks' own path) and judged.
#include "eval/bench/score.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "eval/bench/wcs_check.h"
#include "skyreg/calibrate/wcs.h"
#include "skyreg/camera/intrinsics.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::bench {
namespace {

namespace fs = std::filesystem;

RaDec Deg(double ra, double dec) { return {ra * kDegToRad, dec * kDegToRad}; }

TEST(BenchScore, SeparationOfKnownPairs) {
  // Exact by construction: a quarter of the equator, a pole to the equator, and 1 arcsec in Dec.
  EXPECT_NEAR(SeparationDeg(Deg(0, 0), Deg(90, 0)), 90.0, 1e-12);
  EXPECT_NEAR(SeparationDeg(Deg(10, 90), Deg(200, 0)), 90.0, 1e-12);
  EXPECT_NEAR(SeparationDeg(Deg(45, 30), Deg(45, 30 + 1.0 / 3600)) * 3600, 1.0, 1e-6);
  // Across RA = 0 near the pole: 2 deg of RA at Dec 89 is 2 cos(89 deg) deg to first order.
  EXPECT_NEAR(SeparationDeg(Deg(359, 89), Deg(1, 89)), 2 * std::cos(89 * kDegToRad), 1e-5);
}

TEST(BenchScore, VerdictFromTheCentreOffset) {
  const RaDec truth = Deg(120, -30);
  const double field = 10.0;  // threshold 0.1 x 10 deg = 1 deg
  EXPECT_EQ(ScoreBlind(std::nullopt, truth, field).verdict, Verdict::kNotSolved);
  EXPECT_EQ(ScoreBlind(std::nullopt, truth, field).centre_offset_deg, -1);
  const BlindScore right = ScoreBlind(Deg(120, -29.5), truth, field);
  EXPECT_EQ(right.verdict, Verdict::kSolved);
  EXPECT_NEAR(right.centre_offset_deg, 0.5, 1e-9);
  EXPECT_EQ(ScoreBlind(Deg(120, -28.9), truth, field).verdict, Verdict::kFalse);  // 1.1 deg
  EXPECT_EQ(ScoreBlind(Deg(300, 30), truth, field).verdict, Verdict::kFalse);     // the far side
  EXPECT_EQ(ScoreBlind(RaDec{std::nan(""), 0}, truth, field).verdict, Verdict::kFalse);
  VerdictOptions strict;
  strict.max_centre_offset_fraction = 0.01;
  EXPECT_EQ(ScoreBlind(Deg(120, -29.5), truth, field, strict).verdict, Verdict::kFalse);
  EXPECT_THROW(ScoreBlind(Deg(0, 0), truth, 0.0), InputError);
  strict.max_centre_offset_fraction = 0;
  EXPECT_THROW(ScoreBlind(Deg(0, 0), truth, field, strict), InputError);
}

TEST(BenchScore, MedianPercentileAndMatching) {
  EXPECT_EQ(Median({}), 0.0);
  EXPECT_EQ(Median({3, 1, 2}), 2.0);
  EXPECT_EQ(Median({4, 1, 3, 2}), 2.5);  // numpy.median([4, 1, 3, 2])
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) v.push_back(i);
  EXPECT_EQ(Percentile(v, 0.99), 99.0);  // nearest rank: v[round(0.99 * 99)] = v[98]
  EXPECT_EQ(Percentile(v, 1.0), 100.0);
  const std::vector<Eigen::Vector2d> truth{{10, 10}, {50, 50}, {90, 10}};
  const std::vector<Eigen::Vector2d> found{{50.5, 49.5}, {10.2, 9.9}, {95, 10}};
  const std::vector<int> m = MatchNearest(truth, found, 100, 100, 1.5);
  EXPECT_EQ(m, (std::vector<int>{1, 0, -1}));  // (95, 10) is 5 px from (90, 10)
}

// A TAN WCS of a pinhole camera looking at `bore` (principal point at the image centre).
WcsSolution WcsLookingAt(const RaDec& bore) {
  Intrinsics k;
  k.width = 1600;
  k.height = 1200;
  k.fx = k.fy = 4000;  // 22.6 deg across
  k.cx = 0.5 * (k.width - 1);
  k.cy = 0.5 * (k.height - 1);
  const Eigen::Vector3d d(std::cos(bore.dec_rad) * std::cos(bore.ra_rad),
                          std::cos(bore.dec_rad) * std::sin(bore.ra_rad), std::sin(bore.dec_rad));
  const Eigen::Quaterniond cam_from_icrs = Eigen::Quaterniond::FromTwoVectors(d, Eigen::Vector3d::UnitZ());
  return FitTanSipIcrs(k, cam_from_icrs, std::nullopt);
}

bool HaveAstropy() {
  return std::system("/usr/bin/python3 -c 'import astropy.wcs, numpy' > /dev/null 2>&1") == 0;
}

TEST(BenchScore, AstropyReadsAKnownOffsetWcsAndTheVerdictFollows) {
  if (!HaveAstropy()) GTEST_SKIP() << "/usr/bin/python3 has no astropy/numpy";
  const fs::path dir = fs::temp_directory_path() / ("skyreg_bench_score_test_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const RaDec truth = Deg(83.8, -5.4);
  const double field = 2 * std::atan(800.0 / 4000.0) * kRadToDeg;  // 22.6 deg: threshold 2.26 deg
  // Pointing errors along Dec of 1 deg (under the threshold) and 4 deg (over it).
  WriteWcsHeader((dir / "near.wcs").string(), WcsLookingAt(Deg(83.8, -4.4)));
  WriteWcsHeader((dir / "far.wcs").string(), WcsLookingAt(Deg(83.8, -1.4)));
  const Eigen::Vector2d centre(799.5, 599.5);
  const auto centres = PixelsToWorld("/usr/bin/python3", dir, {{dir / "near.wcs", {centre}},
                                                                {dir / "far.wcs", {centre}}});
  ASSERT_EQ(centres.size(), 2u);
  const BlindScore near = ScoreBlind(centres[0].at(0), truth, field);
  const BlindScore far = ScoreBlind(centres[1].at(0), truth, field);
  // The centre pixel is the reference pixel: astropy returns CRVAL, the offsets are exact to
  // the TAN fit's residual (0.005 px = 1e-6 deg here).
  EXPECT_NEAR(near.centre_offset_deg, 1.0, 1e-5);
  EXPECT_NEAR(far.centre_offset_deg, 4.0, 1e-5);
  EXPECT_EQ(near.verdict, Verdict::kSolved);
  EXPECT_EQ(far.verdict, Verdict::kFalse);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace skyreg::bench
