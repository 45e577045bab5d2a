// skyreg/identify/identify.h: star identification with a pointing prior (PAPER.md steps 3-6).
//
// What: given the star centroids detected in one image (OBSERVED) and the catalogue stars
// predicted for that image with the NOMINAL camera at the mount's reported pointing
// (REFERENCE, the paper's "simulated star map", its field widened by the pointing tolerance),
// find which observed star is which reference star, the rotation between the true and the
// nominal camera frames, the image parity and the focal-length scale.
//
// Method (Zhang et al. 2017, section 2.2-3.1; PAPER.md "Where the paper is loose"):
//  1. Quadrilaterals of bright observed stars whose diagonals cross; features are the two
//     simple ratios of the diagonals (eq. 17) and the main-diagonal length, vertices in a
//     canonical order (quad.h). Longest main diagonal first, as the paper picks it, among the
//     brightest 8 stars; tiers of 4 fainter stars (and more reference stars) are added when no
//     hypothesis verifies.
//  2. Candidates from a bucket grid (quad.h, one counting sort) over the same features of the quads of the brightest
//     reference stars (no scan of all 4-star combinations), ranked by eq. 22.
//  3. Scale from the quad's angular sizes, rotation by SVD (Wahba's problem, det +1, wahba.h);
//     parity from the orientation of the quad (a mirrored image: observed x flipped). The
//     hypothesis must fit its four stars within the gate, keep the scale within the focal
//     tolerance and the boresight within the pointing tolerance.
//  4. Every other observed star matched by a gated nearest-neighbour test after rotation
//     (eq. 23 with unit vectors reduces to this), after a quick test (3 of the 16 brightest
//     other stars must match), then VERIFIED against chance (chance.h): the match count must
//     be improbable under random star positions, log-odds above a threshold, as
//     astrometry.net does. Otherwise the next candidate is tried.
//  5. A refit (rotation + scale; pairs beyond a robust gate dropped and refitted) and a second,
//     tighter matching pass over all stars, which must pass the chance test too.
// Features use the caller's reference uv_px (the predicted map); all geometry after the quad
// uses dir_in_cam, so a distorted or approximate predicted map only affects the quad search.
// Steps 1-3 are the candidate source (identify/quad_source.h), 4-5 the verification
// (identify/verify.h); hypothesis.h is the seam between them, where another source plugs in.
//
// Measured (docs/experiments.md, `skyreg experiment identify --preset P --frames N`, idle
// machine, 2026-12-14): paper envelope every frame, 100 % of stars, median 0.7 ms; pointing
// error 2 deg and focal +-10 % (wide-prior, 100 frames) every frame, median 5.4 ms; random
// preset 1000 frames, none accepted.
//
// Frames and units (CONVENTIONS.md): pixels 0-based, pixel centre at integer coordinates, u
// right, v down; camera +x toward +u, +y toward +v, +z out along the optical axis. All
// angles in radians. "Nominal camera frame" = the frame in which the reference dirs are given.
//
// The observed star i is turned into a unit direction in the OBSERVED (true) camera frame by
//   ObservedDirInObsCam(uv_i, camera, parity, scale)
//     = normalize( parity * (u - cx) / (scale * fx), (v - cy) / (scale * fy), 1 ),
// and the result's rotation maps it into the nominal frame:
//   reference_dir_in_cam ~= ref_cam_from_obs_cam * ObservedDirInObsCam(...).
// So parity -1 means the true camera has fx < 0 relative to the nominal one (CONVENTIONS.md),
// and scale = f_true / f_nominal. The principal point is taken as nominal (in a narrow field
// an offset of the principal point is indistinguishable from a small rotation; the calibrate
// stage fits it).
//
// Failure: "not identified" is a value (identified = false, summary.reason says why, e.g.
// "no quad hypothesis verified: best had 5 matches, 3.2 expected by chance"). Bad input
// (non-finite values, non-positive focal length, reference direction behind the camera,
// invalid options) throws InputError.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "skyreg/util/units.h"

namespace skyreg {

// One detected star. `flux` orders the stars (brighter first); any monotonic flux measure.
struct ObservedStar {
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();  // centroid, pixels
  double flux = 0;                                  // larger = brighter
};

// One catalogue star predicted with the nominal camera at the reported pointing.
struct ReferenceStar {
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();        // predicted pixel (may lie outside image)
  Eigen::Vector3d dir_in_cam = Eigen::Vector3d::UnitZ();  // unit direction, nominal cam frame
  int catalog_index = -1;  // caller's index into its catalogue (passed through untouched)
  double mag = 0;          // magnitude (smaller = brighter), orders the stars
};

// The nominal pinhole camera (distortion is the calibrate stage's business).
struct NominalCamera {
  double fx_px = 0;  // nominal focal length in pixels (> 0)
  double fy_px = 0;  // nominal focal length in pixels (> 0)
  double cx_px = 0;  // principal point, pixels
  double cy_px = 0;
  int width_px = 0;  // image size, pixels
  int height_px = 0;
};

struct IdentifyOptions {
  // How far the true boresight may be from the reported one; hypotheses whose boresight is
  // further away (plus pointing_slack_rad) are rejected. The reference map must be widened by
  // at least this much. 0 disables the check.
  double pointing_tolerance_rad = 2.0 * kDegToRad;
  // Extra room on the pointing check (principal-point offset, field rotation).
  double pointing_slack_rad = 0.25 * kDegToRad;
  // |f_true / f_nominal - 1| allowed; sets the loose length window of the quad search.
  double focal_tolerance = 0.10;
  // Image parity: 0 = solve it, +1 / -1 = only accept that parity.
  int parity = 0;

  // Quad features: tolerance on each simple ratio (noise + the projective difference between
  // gnomonic maps at tangent points a few degrees apart, ~1e-3).
  double ratio_tolerance = 0.01;
  // Eq. 22 weight of the length term, per PERCENT of main-diagonal length (see quad.h).
  double lambda1 = 0.005;
  // Observed quads: stars of the first tier, stars added per tier, and the last tier.
  int initial_quad_stars = 8;
  int quad_stars_step = 4;
  int max_quad_stars = 16;
  // Reference stars used for quads in a tier: (observed quad stars) x (reference area / image
  // area) x this margin, at most max_reference_quad_stars. The brightest observed stars are
  // about as many reference stars per image area; the tiers, not the margin, absorb the
  // misfits (spurious bright detections, colour and saturation effects), because the index
  // grows as the fourth power of this number.
  double reference_star_margin = 1.0;
  int max_reference_quad_stars = 80;
  // Observed quads whose main diagonal is shorter than this fraction of the image diagonal are
  // not used (ratio noise grows as the quad shrinks).
  double min_quad_diagonal_fraction = 0.15;
  // Observed quads whose diagonals cross further than this fraction of the image diagonal from
  // the principal point are not used: central crossings are the paper's preference (section
  // 2.2), and with the pointing tolerance they bound where the reference crossing can lie,
  // which keeps the reference index small.
  double max_crossing_radius_fraction = 0.35;
  // Candidates verified per observed quad (best eq. 22 score first) and in total.
  int max_candidates_per_quad = 20;
  int max_hypotheses = 4000;

  // Matching: gate of the first pass (rotation from 4 stars only), observed pixels.
  double match_gate_px = 10.0;
  // Second pass gate = clamp(refined_gate_sigmas * rms residual (robust, from the median),
  // min_refined_gate_px, match_gate_px).
  double refined_gate_sigmas = 5.0;
  double min_refined_gate_px = 2.0;

  // Verification: accept when -ln P(>= k chance matches | random positions) >= this.
  // ln(1e9) = 20.7 is astrometry.net's default odds to solve (Lang et al. 2010, AJ 139, 1782).
  double log_odds_threshold = 20.7232658369464;  // ln(1e9)
  // A hypothesis also needs at least this many matched stars (quad included).
  int min_matches = 6;

  // Throws InputError naming the field when an option is out of range.
  void Check() const;
};

// A matched pair. Indices are into the caller's observed / reference vectors.
struct IdentifyMatch {
  int observed_index = -1;
  int reference_index = -1;
  double residual_px = 0;  // |observed - predicted| in the observed image, pixels
  Eigen::Vector2d predicted_uv_px = Eigen::Vector2d::Zero();  // reference star in the image
};

// The quadrilateral that produced the accepted hypothesis, canonical vertex order A B C D
// (A B main diagonal, A the end nearer the crossing; C the nearer end of the other diagonal).
struct IdentifyQuad {
  std::array<int, 4> observed = {-1, -1, -1, -1};
  std::array<int, 4> reference = {-1, -1, -1, -1};
  double observed_ratio_main = 0, observed_ratio_other = 0;
  double reference_ratio_main = 0, reference_ratio_other = 0;
  double observed_main_px = 0;   // main diagonal, observed pixels
  double reference_main_px = 0;  // main diagonal, reference pixels
  double score = 0;              // eq. 22
};

// The chance-alignment test (chance.h) of one matching pass.
struct IdentifyVerification {
  int n_tested = 0;                 // observed stars tested (the quad's four excluded)
  int n_matched = 0;                // of those, matched within the gate
  double gate_px = 0;               // gate radius, observed pixels
  double n_reference_in_image = 0;  // reference stars falling inside the image
  double n_expected_by_chance = 0;  // n_tested * P(a random position matches)
  double log_odds = 0;              // -ln P(>= n_matched | random positions)
  // The evidence is chance.h item 4's: leave-one-out residuals within the tight gate_px, its
  // log_odds net of the ln(2 gates) that test costs (a frame of few stars).
  bool tight_gate = false;
};

struct IdentifyTimings {
  double observed_quads_ms = 0;
  double reference_index_ms = 0;
  double search_ms = 0;  // bucket-grid queries and eq. 22 ranking
  double verify_ms = 0;  // hypotheses: rotation, matching, chance test
  double refine_ms = 0;  // refit and second pass
  double total_ms = 0;
};

struct IdentifySummary {
  std::string reason;            // why it failed, or "identified"
  int tiers = 0;                 // tiers of quad stars tried
  int observed_quads = 0;        // observed quads queried
  int reference_quads = 0;       // entries in the reference quad index (last tier)
  int reference_quad_stars = 0;  // reference stars used for quads (last tier)
  int candidates = 0;            // (observed quad, reference quad) pairs from the index
  int hypotheses = 0;            // candidates that got a rotation and a quick match test
  int full_verifications = 0;    // hypotheses that reached the full chance test
  // Best rejected hypothesis (for the reason string).
  int best_rejected_matched = 0;
  double best_rejected_expected = 0;
  double best_rejected_log_odds = 0;
  // One line: "identified 143/160 stars, log-odds 812.4, 7 hypotheses, 1.9 ms".
  std::string BriefReport() const;
};

struct IdentifyResult {
  bool identified = false;
  // reference_dir_in_cam ~= ref_cam_from_obs_cam * ObservedDirInObsCam(uv, camera, parity,
  // scale); a proper rotation (det +1).
  Eigen::Matrix3d ref_cam_from_obs_cam = Eigen::Matrix3d::Identity();
  int parity = 1;                      // +1 normal, -1 mirrored
  double scale = 1.0;                  // f_true / f_nominal
  double rms_residual_px = 0;          // over the final matches
  std::vector<IdentifyMatch> matches;  // one-to-one, sorted by observed index
  IdentifyQuad quad;
  IdentifyVerification first_pass;  // decides acceptance
  IdentifyVerification final_pass;  // after refit, also must pass
  IdentifyTimings timings;
  IdentifySummary summary;
};

// Unit direction of an observed pixel in the observed camera frame (see the top comment).
Eigen::Vector3d ObservedDirInObsCam(const Eigen::Vector2d& uv_px,
                                    const NominalCamera& camera,
                                    int parity,
                                    double scale);

// Identifies the observed stars. Preconditions (InputError otherwise): camera fx, fy > 0 and
// width_px, height_px > 0; every value finite; every reference dir_in_cam has z > 0 (norm is
// normalised here). Observed stars need not be sorted (they are ordered by flux inside).
IdentifyResult IdentifyStars(const std::vector<ObservedStar>& observed,
                             const std::vector<ReferenceStar>& reference,
                             const NominalCamera& camera,
                             const IdentifyOptions& options = {});

}  // namespace skyreg
