#include "skyreg/identify/identify.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cstdio>
#include <random>

#include "eval/testing/identify_synthetic.h"
#include "eval/testing/test_util.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using identify_synthetic::Frame;
using identify_synthetic::FrameSpec;
using identify_synthetic::MakeFrame;
using identify_synthetic::MakeSky;
using identify_synthetic::PaperSky;
using testing::RotationAngleRad;
using identify_synthetic::Score;
using identify_synthetic::ScoreMatches;
using identify_synthetic::Sky;


// Largest disagreement, in pixels of the nominal camera, between where the true and the fitted
// model send the image corners and centre into the reference frame. (The rotation angle alone
// is a poor measure: the roll is determined only to ~sigma / (r sqrt(N)) ~ 3 arcsec, which moves
// the corners by ~0.05 px.)
double ModelErrorPx(const Frame& f, const IdentifyResult& r) {
  const NominalCamera& c = f.camera;
  double worst = 0;
  for (double u : {0.0, c.cx_px, c.width_px - 1.0}) {
    for (double v : {0.0, c.cy_px, c.height_px - 1.0}) {
      // The truth, written out from the frame's own definition (identify_synthetic.h).
      const Eigen::Vector3d true_ray(
          f.parity * (u - c.cx_px) / (f.scale * c.fx_px), (v - c.cy_px) / (f.scale * c.fy_px), 1.0);
      const Eigen::Vector3d truth = f.ref_cam_from_obs_cam * true_ray.normalized();
      const Eigen::Vector3d fitted =
          r.ref_cam_from_obs_cam * ObservedDirInObsCam(Eigen::Vector2d(u, v), c, r.parity, r.scale);
      worst = std::max(worst, std::acos(std::min(1.0, truth.dot(fitted))) * c.fx_px);
    }
  }
  return worst;
}

struct Tally {
  int frames = 0, identified = 0, false_frames = 0;
  Score stars;
  double max_rotation_error_rad = 0, max_scale_error = 0, max_model_error_px = 0;
  void Add(const Frame& f, const IdentifyResult& r) {
    ++frames;
    if (!r.identified) return;
    const Score s = ScoreMatches(f, r);
    const double rot = RotationAngleRad(r.ref_cam_from_obs_cam, f.ref_cam_from_obs_cam);
    // A frame is false when its attitude is wrong (more than 1 arcmin) or its parity.
    if (rot > 60 * kArcsecToRad || r.parity != f.parity) {
      ++false_frames;
      return;
    }
    ++identified;
    stars.with_counterpart += s.with_counterpart;
    stars.correct += s.correct;
    stars.wrong += s.wrong;
    max_rotation_error_rad = std::max(max_rotation_error_rad, rot);
    max_scale_error = std::max(max_scale_error, std::abs(r.scale - f.scale));
    max_model_error_px = std::max(max_model_error_px, ModelErrorPx(f, r));
  }
  double Rate() const { return double(stars.correct) / std::max(1, stars.with_counterpart); }
  double WrongFraction() const {
    return double(stars.wrong) / std::max(1, stars.correct + stars.wrong);
  }
  void Print(const char* name) const {
    std::printf(
        "[%s] frames %d identified %d false %d | stars correct %d / %d (%.4f %%), wrong %d "
        "(%.4f %%) | max rotation error %.2f arcsec, scale error %.2e, model error %.3f px\n",
        name,
        frames,
        identified,
        false_frames,
        stars.correct,
        stars.with_counterpart,
        100 * Rate(),
        stars.wrong,
        100 * WrongFraction(),
        max_rotation_error_rad * kRadToArcsec,
        max_scale_error,
        max_model_error_px);
  }
};

IdentifyOptions OptionsFor(double pointing_tolerance_rad, double focal_tolerance) {
  IdentifyOptions o;
  o.pointing_tolerance_rad = pointing_tolerance_rad;
  o.focal_tolerance = focal_tolerance;
  return o;
}

// The paper's envelope: mount error <= 0.05 deg, reference map 3 arcmin wider than the field
// plus the mount error, focal length used for the prediction within +-2 % of the true one,
// any roll (the mount's roll reading may be far off), centroid noise 0.3 px, 3 % missing,
// 5 spurious detections. Targets (issue 5): identification rate >= 99.5 %, false <= 0.1 %,
// every frame identified.
TEST(IdentifyStars, PaperEnvelope) {
  const Sky sky = PaperSky(1);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> uni(0, 1);
  Tally tally;
  for (int i = 0; i < 60; ++i) {
    FrameSpec spec;
    spec.focal_error = -0.02 + 0.04 * uni(rng);
    spec.pointing_error_rad = 0.05 * kDegToRad * uni(rng);
    spec.widen_rad = (0.05 + 0.05) * kDegToRad;  // mount error + 3 arcmin
    spec.roll_rad = 2 * kPi * uni(rng);
    spec.roll_error_rad = 2 * kPi * uni(rng);
    spec.centroid_sigma_px = 0.3;
    const Frame f = MakeFrame(sky, spec, 3 * kDegToRad, rng);
    const IdentifyResult r =
        IdentifyStars(f.observed, f.reference, f.camera, OptionsFor(0.05 * kDegToRad, 0.05));
    tally.Add(f, r);
    EXPECT_TRUE(r.identified) << "frame " << i << ": " << r.summary.BriefReport();
  }
  tally.Print("paper envelope");
  EXPECT_EQ(tally.identified, tally.frames);
  EXPECT_EQ(tally.false_frames, 0);
  EXPECT_GE(tally.Rate(), 0.995);           // issue 5 target
  EXPECT_LE(tally.WrongFraction(), 0.001);  // issue 5 target
  // Fit over ~200 stars of 0.3 px noise: the model is good to ~0.3 / sqrt(200) = 0.02 px near
  // the centre and a few times that at the corners; 0.25 px is the paper's figure without
  // atmospheric and centroid error. Scale from ~200 stars spread over ~1500 px: ~1e-5.
  EXPECT_LT(tally.max_model_error_px, 0.25);
  EXPECT_LT(tally.max_scale_error, 1e-4);
}

// The paper's own numbers: true f 393.02 mm, prediction with f anywhere in [392.5, 407.5] mm
// (0.5 mm steps), mount error < 0.05 deg; centroid noise 0.5 px (paper section 3.2).
TEST(IdentifyStars, PaperFocalSweep) {
  const Sky sky = PaperSky(3);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> uni(0, 1);
  Tally tally;
  for (double f_nominal_mm = 392.5; f_nominal_mm <= 407.5; f_nominal_mm += 0.5) {
    FrameSpec spec;
    spec.fx_nominal_px = f_nominal_mm / 6.5 * 1000;
    spec.focal_error = 393.02 / f_nominal_mm - 1;
    spec.pointing_error_rad = 0.05 * kDegToRad * uni(rng);
    spec.widen_rad = 0.1 * kDegToRad;
    spec.roll_rad = -24.3 * kDegToRad;
    spec.roll_error_rad = 0.5 * kDegToRad * (uni(rng) - 0.5);
    spec.centroid_sigma_px = 0.5;
    const Frame f = MakeFrame(sky, spec, 3 * kDegToRad, rng);
    const IdentifyResult r =
        IdentifyStars(f.observed, f.reference, f.camera, OptionsFor(0.05 * kDegToRad, 0.05));
    tally.Add(f, r);
    EXPECT_TRUE(r.identified) << "f " << f_nominal_mm << ": " << r.summary.BriefReport();
  }
  tally.Print("paper focal sweep");
  EXPECT_EQ(tally.identified, tally.frames);
  EXPECT_GE(tally.Rate(), 0.995);
  EXPECT_LE(tally.WrongFraction(), 0.001);
  EXPECT_LT(tally.max_model_error_px, 0.35);  // 0.5 px noise: PaperEnvelope's bound x 0.5/0.3
}

// Beyond the paper: mount error up to 2 deg (reference map widened by 2 deg), focal length up
// to 10 % off, any roll, either parity. Target: >= 99 % of frames, no false frame.
TEST(IdentifyStars, WidePriorAnyRollEitherParity) {
  const Sky sky = PaperSky(5);
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> uni(0, 1);
  Tally tally;
  int mirrored = 0;
  for (int i = 0; i < 60; ++i) {
    FrameSpec spec;
    spec.focal_error = -0.1 + 0.2 * uni(rng);
    spec.pointing_error_rad = 2.0 * kDegToRad * uni(rng);
    spec.widen_rad = 2.0 * kDegToRad;
    spec.roll_rad = 2 * kPi * uni(rng);
    spec.roll_error_rad = 2 * kPi * uni(rng);
    spec.parity = i % 3 == 0 ? -1 : 1;
    mirrored += spec.parity < 0;
    const Frame f = MakeFrame(sky, spec, 1 * kDegToRad, rng);
    const IdentifyResult r =
        IdentifyStars(f.observed, f.reference, f.camera, OptionsFor(2.0 * kDegToRad, 0.10));
    tally.Add(f, r);
    if (r.identified) {
      EXPECT_EQ(r.parity, spec.parity);
    } else {
      std::printf("  not identified: frame %d, focal error %.3f, pointing error %.2f deg: %s\n",
                  i,
                  spec.focal_error,
                  spec.pointing_error_rad * kRadToDeg,
                  r.summary.BriefReport().c_str());
    }
  }
  tally.Print("wide prior");
  EXPECT_GT(mirrored, 10);
  EXPECT_GE(tally.identified, 0.99 * tally.frames - 1e-9);  // issue 5 target
  EXPECT_EQ(tally.false_frames, 0);
  EXPECT_GE(tally.Rate(), 0.99);  // same star-level quality expected, a little looser
  EXPECT_LE(tally.WrongFraction(), 0.001);
  EXPECT_LT(tally.max_model_error_px, 0.25);  // as in PaperEnvelope
}

// "A few degrees": mount error up to 4 deg with the reference map widened by 4 deg (about nine
// times the image area), focal length within 5 %. Sky cap of 15 deg at the same density.
TEST(IdentifyStars, FourDegreePointingError) {
  std::mt19937_64 sky_rng(15);
  const Sky sky = MakeSky(11790, 15 * kDegToRad, 10.0, sky_rng);
  std::mt19937_64 rng(16);
  std::uniform_real_distribution<double> uni(0, 1);
  Tally tally;
  for (int i = 0; i < 20; ++i) {
    FrameSpec spec;
    spec.focal_error = -0.05 + 0.1 * uni(rng);
    spec.pointing_error_rad = 4.0 * kDegToRad * uni(rng);
    spec.widen_rad = 4.0 * kDegToRad;
    spec.roll_rad = 2 * kPi * uni(rng);
    spec.roll_error_rad = 2 * kPi * uni(rng);
    const Frame f = MakeFrame(sky, spec, 1 * kDegToRad, rng);
    const IdentifyResult r =
        IdentifyStars(f.observed, f.reference, f.camera, OptionsFor(4.0 * kDegToRad, 0.05));
    tally.Add(f, r);
  }
  tally.Print("4 deg pointing error");
  EXPECT_GE(tally.identified, 19);  // >= 95 %: beyond the targets, a looser bound
  EXPECT_EQ(tally.false_frames, 0);
  EXPECT_LE(tally.WrongFraction(), 0.001);
}

// A mirrored image at the paper's envelope: parity -1 is found and the rotation is proper.
TEST(IdentifyStars, MirroredFrames) {
  const Sky sky = PaperSky(7);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> uni(0, 1);
  Tally tally;
  for (int i = 0; i < 15; ++i) {
    FrameSpec spec;
    spec.parity = -1;
    spec.focal_error = -0.02 + 0.04 * uni(rng);
    spec.pointing_error_rad = 0.05 * kDegToRad * uni(rng);
    spec.roll_rad = 2 * kPi * uni(rng);
    const Frame f = MakeFrame(sky, spec, 3 * kDegToRad, rng);
    const IdentifyResult r =
        IdentifyStars(f.observed, f.reference, f.camera, OptionsFor(0.05 * kDegToRad, 0.05));
    tally.Add(f, r);
    ASSERT_TRUE(r.identified) << r.summary.BriefReport();
    EXPECT_EQ(r.parity, -1);
    EXPECT_NEAR(r.ref_cam_from_obs_cam.determinant(), 1.0, 1e-9);  // proper rotation
  }
  tally.Print("mirrored");
  EXPECT_EQ(tally.false_frames, 0);
  EXPECT_GE(tally.Rate(), 0.995);
}

// Fixing the parity to +1 on a mirrored frame must not produce an identification.
TEST(IdentifyStars, FixedParityRefusesTheMirror) {
  const Sky sky = PaperSky(9);
  std::mt19937_64 rng(10);
  FrameSpec spec;
  spec.parity = -1;
  const Frame f = MakeFrame(sky, spec, 3 * kDegToRad, rng);
  IdentifyOptions o = OptionsFor(0.05 * kDegToRad, 0.05);
  o.parity = 1;
  EXPECT_FALSE(IdentifyStars(f.observed, f.reference, f.camera, o).identified);
  o.parity = -1;
  EXPECT_TRUE(IdentifyStars(f.observed, f.reference, f.camera, o).identified);
}

// Roll is free: the same field at roll 0, 90, 180, 270 and 359 deg with the nominal roll 0.
TEST(IdentifyStars, AnyRoll) {
  const Sky sky = PaperSky(11);
  for (double roll_deg : {0.0, 90.0, 180.0, 270.0, 359.0}) {
    std::mt19937_64 rng(12);  // same field and noise every time
    FrameSpec spec;
    spec.roll_rad = roll_deg * kDegToRad;
    spec.roll_error_rad = -roll_deg * kDegToRad;
    spec.pointing_error_rad = 0.03 * kDegToRad;
    const Frame f = MakeFrame(sky, spec, 3 * kDegToRad, rng);
    const IdentifyResult r =
        IdentifyStars(f.observed, f.reference, f.camera, OptionsFor(0.05 * kDegToRad, 0.05));
    ASSERT_TRUE(r.identified) << "roll " << roll_deg << ": " << r.summary.BriefReport();
    EXPECT_LT(ModelErrorPx(f, r), 0.25);  // as in PaperEnvelope
    const Score s = ScoreMatches(f, r);
    EXPECT_GE(s.correct, 0.995 * s.with_counterpart) << "roll " << roll_deg;
  }
}

// Random (non-sky) observed positions against real reference maps: nothing may be accepted.
// 200 frames here (the benchmark runs 1000): 180 with the narrow and 20 with the wide prior
// (a wide-prior failure searches ~200k reference quads, ~70 ms: the slow case, kept few).
TEST(IdentifyStars, NoIdentificationOfRandomPositions) {
  const Sky sky = PaperSky(13);
  std::mt19937_64 rng(14);
  std::uniform_real_distribution<double> uni(0, 1);
  int accepted = 0;
  double max_log_odds = 0;
  for (int i = 0; i < 200; ++i) {
    const bool wide = i % 10 == 9;
    FrameSpec spec;
    spec.widen_rad = (wide ? 2.0 : 0.1) * kDegToRad;
    spec.roll_rad = 2 * kPi * uni(rng);
    Frame f = MakeFrame(sky, spec, 1 * kDegToRad, rng);
    identify_synthetic::ReplaceObservedByRandom(&f, 50 + static_cast<int>(200 * uni(rng)), rng);
    const IdentifyResult r =
        IdentifyStars(f.observed,
                      f.reference,
                      f.camera,
                      OptionsFor((wide ? 2.0 : 0.05) * kDegToRad, wide ? 0.1 : 0.05));
    accepted += r.identified;
    EXPECT_FALSE(r.summary.reason.empty());
    if (r.identified) ADD_FAILURE() << "frame " << i << ": " << r.summary.BriefReport();
    max_log_odds = std::max(max_log_odds, r.summary.best_rejected_log_odds);
  }
  std::printf("[random positions] 200 frames, accepted %d, best rejected log-odds %.1f\n",
              accepted,
              max_log_odds);
  EXPECT_EQ(accepted, 0);
}

// The chance test itself: a real field reduced to its brightest `n_true` stars plus 150 fainter
// detections at random positions. With 7 true stars the correct quad is found but only 3 other
// stars match, against ~0.6 expected by chance (p ~ 1 - exp(-rho pi 10^2), rho ~ 250 stars /
// 17 Mpx^2): P ~ 2 %, far from the 1e-9 needed, so "not identified" with the figures. With 20
// true stars (16 matches) the same test accepts.
Frame SparseTrueField(int n_true, uint64_t seed) {
  const Sky sky = PaperSky(17);
  std::mt19937_64 rng(seed);
  FrameSpec spec;
  spec.n_spurious = 0;
  spec.missing_fraction = 0;
  Frame f = MakeFrame(sky, spec, 3 * kDegToRad, rng);
  std::vector<int> order(f.observed.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return f.observed[a].flux > f.observed[b].flux;
  });
  Frame g = f;
  g.observed.clear();
  g.truth_sky_index.clear();
  for (int i = 0; i < n_true; ++i) {
    g.observed.push_back(f.observed[order[i]]);
    g.truth_sky_index.push_back(f.truth_sky_index[order[i]]);
  }
  const double faint = f.observed[order[n_true - 1]].flux;
  std::uniform_real_distribution<double> uni(0, 1);
  for (int i = 0; i < 150; ++i) {
    ObservedStar o;
    o.uv_px = Eigen::Vector2d(uni(rng) * spec.width - 0.5, uni(rng) * spec.height - 0.5);
    o.flux = faint * 0.9 * uni(rng);
    g.observed.push_back(o);
    g.truth_sky_index.push_back(-1);
  }
  return g;
}

TEST(IdentifyStars, WeakEvidenceIsNotAnIdentification) {
  const Frame weak = SparseTrueField(7, 18);
  const IdentifyResult r =
      IdentifyStars(weak.observed, weak.reference, weak.camera, OptionsFor(0.05 * kDegToRad, 0.05));
  EXPECT_FALSE(r.identified);
  EXPECT_NE(r.summary.reason.find("expected by chance"), std::string::npos) << r.summary.reason;
  EXPECT_GT(r.summary.full_verifications, 0);
  EXPECT_LT(r.summary.best_rejected_log_odds, 20.7);
  std::printf("[weak evidence] %s\n", r.summary.BriefReport().c_str());

  const Frame strong = SparseTrueField(20, 18);
  const IdentifyResult s = IdentifyStars(
      strong.observed, strong.reference, strong.camera, OptionsFor(0.05 * kDegToRad, 0.05));
  ASSERT_TRUE(s.identified) << s.summary.BriefReport();
  EXPECT_GE(s.final_pass.log_odds, 20.7);
  const Score score = ScoreMatches(strong, s);
  for (const auto& m : s.matches) {
    const int t = strong.truth_sky_index[m.observed_index];
    if (t < 0 || strong.reference[m.reference_index].catalog_index != t) {
      std::printf("wrong: obs %d residual %.2f px gate %.2f truth %d\n",
                  m.observed_index,
                  m.residual_px,
                  s.final_pass.gate_px,
                  t);
    }
  }
  EXPECT_EQ(score.wrong, 0);
  EXPECT_GE(score.correct, 19);  // all 20 true stars but perhaps one
}

TEST(IdentifyStars, TooFewStarsIsAnAnswerNotAnError) {
  NominalCamera cam{1000, 1000, 500, 400, 1000, 800};
  std::vector<ObservedStar> obs(3);
  std::vector<ReferenceStar> ref(10);
  const IdentifyResult r = IdentifyStars(obs, ref, cam);
  EXPECT_FALSE(r.identified);
  EXPECT_EQ(r.summary.reason, "fewer than 4 observed stars");
}

TEST(IdentifyStars, BadInputThrows) {
  NominalCamera cam{1000, 1000, 500, 400, 1000, 800};
  std::vector<ObservedStar> obs(5);
  std::vector<ReferenceStar> ref(5);
  NominalCamera bad = cam;
  bad.fx_px = 0;
  EXPECT_THROW(IdentifyStars(obs, ref, bad), InputError);
  ref[2].dir_in_cam = Eigen::Vector3d(0, 0, -1);  // behind the camera
  EXPECT_THROW(IdentifyStars(obs, ref, cam), InputError);
  ref[2].dir_in_cam = Eigen::Vector3d::UnitZ();
  IdentifyOptions o;
  o.parity = 2;
  EXPECT_THROW(IdentifyStars(obs, ref, cam, o), InputError);
}

// The documented convention of ObservedDirInObsCam, worked by hand: pixel (600, 300) with
// fx = fy = 1000, principal point (500, 400), scale 1.25, parity -1 -> (-100/1250, -100/1250, 1).
TEST(ObservedDirInObsCam, Convention) {
  NominalCamera cam{1000, 1000, 500, 400, 1000, 800};
  const Eigen::Vector3d d = ObservedDirInObsCam(Eigen::Vector2d(600, 300), cam, -1, 1.25);
  EXPECT_LT((d - Eigen::Vector3d(-0.08, -0.08, 1).normalized()).norm(), 1e-15);
}

}  // namespace
}  // namespace skyreg
