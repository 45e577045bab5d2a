// Tests of blind identification (IdentifyBlind) on star lists made from the default catalogue
// through the test's own pinhole + k1 projection (blind_test_util.h), and on random fields.
#include "skyreg/blind/blind.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>

#include "eval/testing/blind_synthetic.h"
#include "skyreg/blind/pattern_index.h"
#include "skyreg/blind/pattern_source.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using blind_test::FieldSpec;
using blind_test::MakeTrueField;
using blind_test::TrueField;

double Separation(const Catalog& cat, uint32_t a, uint32_t b) {
  const double c = std::sin(cat.dec_rad(a)) * std::sin(cat.dec_rad(b)) +
                   std::cos(cat.dec_rad(a)) * std::cos(cat.dec_rad(b)) *
                       std::cos(cat.ra_rad(a) - cat.ra_rad(b));
  return std::acos(std::clamp(c, -1.0, 1.0));
}

TEST(BlindOptions, RejectsBadValues) {
  BlindOptions o;
  EXPECT_NO_THROW(o.Check());
  o.parity = 2;
  EXPECT_THROW(o.Check(), InputError);
  o = {};
  o.fov_min_deg = 30;
  o.fov_max_deg = 20;
  EXPECT_THROW(o.Check(), InputError);
  o = {};
  o.max_pattern_stars = 3;
  EXPECT_THROW(o.Check(), InputError);
  o = {};
  o.centroid_sigma_px = 0;
  EXPECT_THROW(o.Check(), InputError);
}

// The default catalogue and an index of it for 8..64 deg fields (built once, in a temporary
// file: the 1..90 deg default takes longer than a test should).
class BlindSky : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!std::filesystem::exists(DefaultCatalogPath())) return;
    catalog_ = std::make_unique<Catalog>(LoadDefaultCatalog());
    path_ = std::filesystem::temp_directory_path() /
            ("skyreg-blind-test-" + std::to_string(::getpid()) + ".idx");
    PatternIndexBuildOptions options;
    options.fov_min_deg = 8;
    options.fov_max_deg = 64;
    BuildPatternIndex(*catalog_, options, path_);
    index_ = std::make_unique<PatternIndex>(PatternIndex::Open(path_));
  }
  static void TearDownTestSuite() {
    index_.reset();
    catalog_.reset();
    if (!path_.empty()) std::filesystem::remove(path_);
  }
  void SetUp() override {
    if (!catalog_) GTEST_SKIP() << "default catalogue " << DefaultCatalogPath() << " absent";
  }

  // Runs `count` fields from `spec` (fov log-uniform in [fov_lo, fov_hi], parity alternating)
  // and checks each identification against the truth. Returns the number identified.
  int RunFields(FieldSpec spec, double fov_lo, double fov_hi, int count, unsigned seed,
                bool random_k1_sign = false) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    int identified = 0;
    const double k1 = spec.k1;
    for (int i = 0; i < count; ++i) {
      spec.fov_deg = fov_lo * std::pow(fov_hi / fov_lo, uni(rng));
      spec.parity = i % 2 ? -1 : 1;
      spec.k1 = random_k1_sign && uni(rng) < 0.5 ? -k1 : k1;
      const TrueField truth = MakeTrueField(*catalog_, spec, rng);
      const BlindResult r = IdentifyBlind(truth.uv, spec.width, spec.height, *index_, *catalog_);
      SCOPED_TRACE("field " + std::to_string(i) + " fov " + std::to_string(spec.fov_deg) + " k1 " +
                   std::to_string(spec.k1) + " parity " + std::to_string(spec.parity) + ": " +
                   r.BriefReport());
      if (!r.identified) {
        std::printf("not identified: field %d fov %.2f k1 %+.3f parity %+d, %zu stars: %s\n", i,
                    spec.fov_deg, spec.k1, spec.parity, truth.uv.size(), r.BriefReport().c_str());
        continue;
      }
      ++identified;
      // Attitude to a fraction of a pixel, split into the boresight (any direction) and the
      // roll about it (poorly constrained on narrow fields: 0.3 px noise over a 1000 px field
      // gives ~1e-4 rad of roll). The refit uses ~40 stars with 0.3 px noise: boresight error
      // ~0.3 / sqrt(40) px; 0.5 px allows the k1 fit's correlation with it on wide fields, and
      // 0.5 px of roll at the image corner. A wrong identification is degrees off.
      const double pixel_rad = 1.0 / truth.focal_px;
      const Eigen::Vector3d bore = r.cam_from_icrs.inverse() * Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d bore_true = truth.cam_from_icrs.inverse() * Eigen::Vector3d::UnitZ();
      const double bore_err = std::acos(std::min(1.0, bore.dot(bore_true)));
      const double total_err = r.cam_from_icrs.angularDistance(truth.cam_from_icrs);
      const double roll_err = std::sqrt(std::max(0.0, total_err * total_err - bore_err * bore_err));
      const double half_diag_px = 0.5 * std::hypot(spec.width, spec.height);
      EXPECT_LT(bore_err, 0.5 * pixel_rad) << "boresight error " << bore_err * kRadToArcsec << " arcsec";
      EXPECT_LT(roll_err * half_diag_px, 0.5) << "roll error " << roll_err * kRadToArcsec << " arcsec";
      EXPECT_EQ(r.parity, spec.parity);
      // Focal length: 0.2 % (0.3 px noise over ~1000 px baselines; k1 trades against f on wide
      // fields).
      EXPECT_NEAR(r.focal_px, truth.focal_px, 2e-3 * truth.focal_px);
      // Every matched pair is the star the test put there.
      int wrong = 0;
      for (const BlindMatch& m : r.matches) {
        // A pair is wrong when the detection is spurious or the catalogue star is not the one
        // the test put there, unless the two lie within 2 px (a close double: the detection
        // would be their blend).
        const int t = truth.catalog_index[m.observed_index];
        if (t != static_cast<int>(m.catalog_index) &&
            (t < 0 || Separation(*catalog_, t, m.catalog_index) > 2 * pixel_rad)) {
          ++wrong;
          std::printf("wrong pair: observed %d (truth %d) -> catalogue %u, residual %.2f px\n",
                      m.observed_index, truth.catalog_index[m.observed_index], m.catalog_index,
                      m.residual_px);
        }
      }
      EXPECT_EQ(wrong, 0);
      if (std::abs(spec.k1) > 0) {
        EXPECT_NEAR(r.k1, spec.k1, 0.01);  // 40 stars fix k1 well
      }
    }
    return identified;
  }

  static std::unique_ptr<Catalog> catalog_;
  static std::unique_ptr<PatternIndex> index_;
  static std::filesystem::path path_;
};
std::unique_ptr<Catalog> BlindSky::catalog_;
std::unique_ptr<PatternIndex> BlindSky::index_;
std::filesystem::path BlindSky::path_;

TEST_F(BlindSky, IdentifiesCleanFieldsAnywhereBothParities) {
  FieldSpec spec;
  // Every field has >= 40 catalogue stars at V <= 9 from 10 deg up; all must be identified.
  EXPECT_EQ(RunFields(spec, 10, 60, 40, 1), 40);
}

TEST_F(BlindSky, IdentifiesWideFieldsWithFivePercentBarrelOrPincushion) {
  FieldSpec spec;
  spec.k1 = 0.05;
  EXPECT_EQ(RunFields(spec, 40, 64, 20, 2, /*random_k1_sign=*/true), 20);
}

TEST_F(BlindSky, IdentifiesFieldsWithMissingStarsAndSpuriousDetections) {
  FieldSpec spec;
  spec.drop_fraction = 0.2;
  spec.spurious = 6;
  spec.mag_scatter = 0.5;
  // Measured: 28 of 30 (the two misses: 0.5 mag of order scatter and 20 % dropped leave too
  // few of the index's own neighbour patterns among the brightest 16). Every identified field
  // is checked against the truth above.
  EXPECT_GE(RunFields(spec, 10, 50, 30, 3), 27);
}

// The pattern-index search on its own (the candidate source of identify's seam): on clean
// fields one of its first hypotheses pairs 4 observed stars with the catalogue stars the
// simulator put there, and its alignment (4-star fit: rotation, focal length, parity) is near
// the truth; every hypothesis keeps the CONTRACT of pattern_source.h.
TEST_F(BlindSky, PatternSourceYieldsTheTrueStarsEarly) {
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  BlindOptions options;
  options.max_hypotheses = 2000;
  for (int i = 0; i < 10; ++i) {
    FieldSpec spec;
    spec.fov_deg = 10 * std::pow(4.0, uni(rng));
    spec.parity = i % 2 ? -1 : 1;
    const TrueField truth = MakeTrueField(*catalog_, spec, rng);
    SCOPED_TRACE("field " + std::to_string(i) + " fov " + std::to_string(spec.fov_deg));
    blind_internal::PatternIndexSource source(truth.uv, spec.width, spec.height, *index_, options);
    identify_internal::Hypothesis h;
    bool found = false;
    while (!found && source.Next(&h)) {
      const Intrinsics& k = h.alignment.camera;
      ASSERT_EQ(k.fy, std::abs(k.fx));
      ASSERT_EQ(k.cx, 0.5 * (spec.width - 1));
      ASSERT_EQ(k.cy, 0.5 * (spec.height - 1));
      ASSERT_FALSE(k.HasDistortion());
      ASSERT_NEAR(h.alignment.ref_cam_from_obs_cam.determinant(), 1.0, 1e-9);
      found = true;
      for (int v = 0; v < 4; ++v)
        found = found && truth.catalog_index[h.observed_quad.vertex[v]] == h.reference_quad.vertex[v];
    }
    ASSERT_TRUE(found) << source.stats().hypotheses << " hypotheses";
    EXPECT_LT(source.stats().hypotheses, 200);
    EXPECT_EQ(h.alignment.parity(), truth.parity);
    // Two rounds of the 4-star focal fit from the trial focal length: within a few per cent
    // (the verification refits it).
    EXPECT_NEAR(h.alignment.camera.fy, truth.focal_px, 0.03 * truth.focal_px);
    // The boresight from 4 stars with 0.3 px noise: within a few pixels' angle.
    const Eigen::Vector3d bore = h.alignment.ref_cam_from_obs_cam * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d bore_true = truth.cam_from_icrs.inverse() * Eigen::Vector3d::UnitZ();
    EXPECT_LT(std::acos(std::min(1.0, bore.dot(bore_true))) * truth.focal_px, 10.0);
  }
}

TEST_F(BlindSky, RandomStarFieldsAreNeverIdentified) {
  // Uniform positions, 8..60 stars (a random field has no scale: the star count and the
  // image shape are what vary). Any identification is false.
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  int identified = 0;
  for (int i = 0; i < 40; ++i) {
    const int width = i % 3 == 0 ? 4000 : 1600, height = i % 3 == 0 ? 3000 : 1200;
    const int n = 8 + static_cast<int>(uni(rng) * 53);
    std::vector<Eigen::Vector2d> uv;
    for (int k = 0; k < n; ++k) uv.push_back({uni(rng) * (width - 1), uni(rng) * (height - 1)});
    BlindOptions options;
    options.max_pattern_stars = 10;  // keeps the test to seconds; the selftest runs 16
    const BlindResult r = IdentifyBlind(uv, width, height, *index_, *catalog_, options);
    EXPECT_FALSE(r.identified) << "random field " << i << ": " << r.BriefReport();
    identified += r.identified;
    EXPECT_FALSE(r.reason.empty());
    // "Not solved" says which check refused the best hypothesis, with its numbers (issue 21:
    // "best log-odds 118.7 (needs 20.7)" read as a pass), or that none got that far.
    if (!r.best_rejection.empty()) {
      EXPECT_NE(r.reason.find(r.best_rejection), std::string::npos) << r.reason;
      EXPECT_NE(r.best_rejection.find(" was refused: "), std::string::npos) << r.best_rejection;
      const bool named = r.best_rejection.find("log-odds ") != std::string::npos &&
                         (r.best_rejection.find(" < ") != std::string::npos ||
                          r.best_rejection.find(" > limit ") != std::string::npos);
      EXPECT_TRUE(named) << r.best_rejection;
    } else {
      EXPECT_NE(r.reason.find("none reached the final chance test"), std::string::npos) << r.reason;
    }
  }
  EXPECT_EQ(identified, 0);
}

// Acceptance limits that scale with the image (issue 21 section 4: a 12 Mpx phone frame was
// refused by the rms limit while the same frame shrunk 2x solved). The same sky at 1x and 2x
// the resolution: every pixel quantity doubles (image size, focal length, centroid noise, the
// distortion beyond k1 that the blind model does not fit, the PSF). Both must be identified
// with the stars the test put there; before the limits followed the PSF, the 2x fields were
// refused ("rms ... px > limit 2.00 px") while the 1x ones solved.
TEST_F(BlindSky, TheSameSkyAtTwiceTheResolutionIsJudgedTheSame) {
  int identified[2] = {0, 0};
  int refused_without_psf = 0;
  const int kFields = 6;
  const double kK2 = 2.0;
  for (int field = 0; field < kFields; ++field) {
    for (int s = 1; s <= 2; ++s) {
      std::mt19937_64 rng(500 + field);
      FieldSpec spec;
      spec.width = 1600 * s;
      spec.height = 1200 * s;
      spec.fov_deg = 30;
      spec.centroid_sigma_px = 0;  // added below, in proportion to the PSF
      TrueField truth = MakeTrueField(*catalog_, spec, rng);
      // A k2 the blind model (k1 only) does not hold: 2.5 % at the corner (normalised radius
      // 0.335 there), and 0.9 px x s of centroid noise (faint stars in a 3 px x s PSF).
      std::mt19937_64 noise(900 + field);
      std::normal_distribution<double> gauss(0.0, 1.0);
      const Eigen::Vector2d c(0.5 * (spec.width - 1), 0.5 * (spec.height - 1));
      for (Eigen::Vector2d& uv : truth.uv) {
        const double r2 = ((uv - c) / truth.focal_px).squaredNorm();
        uv = c + (uv - c) * (1.0 + kK2 * r2 * r2) +
             0.9 * s * Eigen::Vector2d(gauss(noise), gauss(noise));
      }
      BlindOptions options;
      if (s == 2) {
        // The limits of before (no PSF given: the pixel constants of a 2.5 px PSF). The true
        // hypothesis comes within the first 3; 50 keep the refused search short (under ASan).
        BlindOptions fixed_options = options;
        fixed_options.max_hypotheses = 50;
        const BlindResult fixed = IdentifyBlind(truth.uv, spec.width, spec.height, *index_,
                                                *catalog_, fixed_options);
        std::printf("field %d at 2x, no PSF: %s\n", field, fixed.BriefReport().c_str());
        refused_without_psf += !fixed.identified &&
                               fixed.best_rejection.find("> limit 2.00 px") != std::string::npos;
      }
      options.psf_fwhm_px = 3.0 * s;
      const BlindResult r = IdentifyBlind(truth.uv, spec.width, spec.height, *index_, *catalog_,
                                          options);
      std::printf("field %d at %dx: %s\n", field, s, r.BriefReport().c_str());
      if (!r.identified) continue;
      ++identified[s - 1];
      int wrong = 0;
      for (const BlindMatch& m : r.matches) {
        const int t = truth.catalog_index[m.observed_index];
        wrong += t != static_cast<int>(m.catalog_index) &&
                 (t < 0 || Separation(*catalog_, t, m.catalog_index) > 2.0 / truth.focal_px);
      }
      EXPECT_EQ(wrong, 0) << "field " << field << " at " << s << "x";
      const Eigen::Vector3d bore = r.cam_from_icrs.inverse() * Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d bore_true = truth.cam_from_icrs.inverse() * Eigen::Vector3d::UnitZ();
      EXPECT_LT(std::acos(std::min(1.0, bore.dot(bore_true))) * truth.focal_px, 2.0 * s);
    }
  }
  EXPECT_EQ(identified[0], kFields);
  EXPECT_EQ(identified[1], kFields);
  // Measured: every 2x field was refused by the fixed limit (rms 2.18-3.21 px > 2.00 px) while
  // its 1x copy solved with rms 1.17-1.64 px.
  EXPECT_EQ(refused_without_psf, kFields);
}

// The wider limits of a wide PSF still refuse every random field (the chance test is what
// refuses them; the gates grow with the PSF, and with them the chance of a match).
TEST_F(BlindSky, RandomStarFieldsWithAWidePsfAreNeverIdentified) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  int identified = 0;
  for (int i = 0; i < 20; ++i) {
    const int width = i % 2 == 0 ? 4000 : 3200, height = i % 2 == 0 ? 3000 : 2400;
    const int n = 8 + static_cast<int>(uni(rng) * 53);
    std::vector<Eigen::Vector2d> uv;
    for (int k = 0; k < n; ++k) uv.push_back({uni(rng) * (width - 1), uni(rng) * (height - 1)});
    BlindOptions options;
    options.max_pattern_stars = 10;
    options.psf_fwhm_px = i % 2 == 0 ? 6.0 : 10.0;  // PSF scale 2.4 and 4
    const BlindResult r = IdentifyBlind(uv, width, height, *index_, *catalog_, options);
    EXPECT_FALSE(r.identified) << "random field " << i << ": " << r.BriefReport();
    identified += r.identified;
  }
  EXPECT_EQ(identified, 0);
}

TEST_F(BlindSky, TooFewStarsIsAReasonNotAnError) {
  const std::vector<Eigen::Vector2d> uv = {{1, 2}, {300, 40}, {50, 600}};
  const BlindResult r = IdentifyBlind(uv, 1600, 1200, *index_, *catalog_);
  EXPECT_FALSE(r.identified);
  EXPECT_EQ(r.reason, "fewer than 4 observed stars");
}

TEST_F(BlindSky, BadInputThrows) {
  std::vector<Eigen::Vector2d> uv = {{1, 2}, {300, 40}, {50, 600}, {NAN, 4}};
  EXPECT_THROW(IdentifyBlind(uv, 1600, 1200, *index_, *catalog_), InputError);
  uv[3] = {5, 5};
  EXPECT_THROW(IdentifyBlind(uv, 0, 1200, *index_, *catalog_), InputError);
  const Catalog other = blind_test::RandomSkyCatalog(1000, 1);
  EXPECT_THROW(IdentifyBlind(uv, 1600, 1200, *index_, other), InputError);
}

}  // namespace
}  // namespace skyreg
