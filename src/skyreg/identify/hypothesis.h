// skyreg/identify/hypothesis.h: what the two stages of IdentifyStars share (internal header of
// identify; namespace skyreg::identify_internal).
//
// IdentifyStars (identify.h) is two stages with one seam between them (LOST: one interface
// per stage):
//   candidate generation  a HypothesisSource yields hypotheses best first: an alignment
//                         (rotation and the observed camera: camera/intrinsics.h, so focal
//                         length, parity, principal point and distortion) and the four star
//                         pairs it came from
//                         (quad_source.h: the paper's quads of the hinted reference map);
//   verification          VerifyHypothesis (verify.h): quick test, gated matching, chance test,
//                         robust refit, second pass; the first hypothesis it accepts is the
//                         answer.
// Another candidate source implements HypothesisSource: blind/pattern_source.h (the pattern
// index: rotation, focal length, parity) does. Its hypotheses go through the same
// VerifyHypothesis, each on a StarField of the catalogue stars around it (blind/blind.cc), with
// the pattern index's VerifyPlan; both accept only through the one false-positive argument of
// chance.h.
//
// Stars are addressed by RANK: observed stars by decreasing flux, reference stars by
// increasing magnitude (stable orders, so ties keep the caller's order); StarField maps ranks
// back to the caller's indices.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/identify/identify.h"
#include "skyreg/identify/point_index.h"
#include "skyreg/identify/quad.h"

namespace skyreg::identify_internal {

// The camera hypothesis: reference_dir_in_cam ~= ref_cam_from_obs_cam * camera.CamFromImg(uv),
// the observed camera being the full model of camera/intrinsics.h (fx < 0 for a mirrored
// image, principal point, Brown distortion). The hinted sources give the nominal pinhole
// scaled, ScaledCamera(nominal, parity, scale); then camera.CamFromImg(uv) is identify.h's
// ObservedDirInObsCam(uv, nominal, parity, scale).
struct Alignment {
  Eigen::Matrix3d ref_cam_from_obs_cam = Eigen::Matrix3d::Identity();  // proper rotation
  Intrinsics camera;  // the observed camera (width, height as the image's)
  int parity() const { return camera.Parity(); }
};

// The nominal pinhole with focal lengths times `scale` and the sign of fx `parity`:
// fx = parity * (scale * fx_px), fy = scale * fy_px, the nominal principal point, no distortion.
Intrinsics ScaledCamera(const NominalCamera& nominal, int parity, double scale);

// One hypothesis of a candidate source: the alignment fitted to four star pairs. The pairs are
// observed_quad.vertex[i] <-> reference_quad.vertex[i]; a source that is not quad based fills
// vertex[] and leaves the feature fields at 0. Observed vertices are observed ranks; reference
// vertices are ranks of the source's reference set (the StarField's reference ranks for the
// hinted sources, catalogue indices for the pattern-index source of blind/).
struct Hypothesis {
  Alignment alignment;
  QuadFeature observed_quad;
  QuadFeature reference_quad;
  double score = 0;  // the source's ranking score (eq. 22 for quads), smaller = better
};

// The observed and reference stars of one identification, in rank order, with the geometry
// both stages need. Holds copies (the caller's vectors may go away).
class StarField {
 public:
  // Preconditions as IdentifyStars (validated there): finite values, dir_in_cam.z > 0.
  StarField(const std::vector<ObservedStar>& observed,
            const std::vector<ReferenceStar>& reference,
            const NominalCamera& camera);

  const NominalCamera& camera() const { return camera_; }
  int num_observed() const { return static_cast<int>(obs_uv_.size()); }
  int num_reference() const { return static_cast<int>(ref_dir_.size()); }
  double image_diagonal_px() const { return image_diagonal_px_; }
  // By rank.
  const std::vector<Eigen::Vector2d>& observed_uv_px() const { return obs_uv_; }
  const std::vector<Eigen::Vector2d>& reference_uv_px() const { return ref_uv_; }
  const Eigen::Vector3d& reference_dir_in_cam(int rank) const { return ref_dir_[rank]; }
  // Rank -> the caller's index.
  int observed_index(int rank) const { return obs_order_[rank]; }
  int reference_index(int rank) const { return ref_order_[rank]; }

  // The nominal camera as an alignment: identity rotation, ScaledCamera(camera(), 1, 1).
  Alignment NominalAlignment() const;
  // f_true / f_nominal of `a`: a.camera.fy / camera().fy_px.
  double Scale(const Alignment& a) const { return a.camera.fy / camera_.fy_px; }

  // Unit direction of observed star `rank` in the observed camera frame (a.camera's
  // CamFromImg; NaN when its undistortion fails).
  Eigen::Vector3d ObservedDir(int rank, const Alignment& a) const;
  // Reference star `rank` predicted in the observed image, pixels (a.camera's ImgFromCam);
  // false behind the camera or outside the distortion's valid region.
  bool PredictInImage(int rank, const Alignment& a, Eigen::Vector2d* uv_px) const;
  // Nearest reference star to observed star `rank` under `a`; distance in observed pixels
  // (on the nominal image plane, times Scale(a)). False when the observed star maps behind
  // the nominal camera.
  bool NearestReference(int rank, const Alignment& a, int* ref_rank, double* distance_px) const;
  // The observed centroids (pixels, by rank) as a k-d tree.
  const PointIndex<2>& observed_pixels() const { return obs_pixels_; }

 private:
  // Gnomonic position of a nominal-frame direction in the nominal image, pixels.
  PointIndex<2>::Point ReferencePlane(const Eigen::Vector3d& dir_in_cam) const;

  NominalCamera camera_;
  std::vector<int> obs_order_, ref_order_;  // rank -> caller's index
  std::vector<Eigen::Vector2d> obs_uv_, ref_uv_;
  std::vector<Eigen::Vector3d> ref_dir_;
  PointIndex<2> ref_plane_;  // reference stars on the nominal image plane
  PointIndex<2> obs_pixels_;  // observed centroids, pixels
  double image_diagonal_px_ = 0;
};

// A candidate source: hypotheses one at a time, best first, until it runs out or its budget
// (IdentifyOptions::max_hypotheses for the quad source) is spent.
class HypothesisSource {
 public:
  virtual ~HypothesisSource() = default;
  // The next hypothesis; false when there is none.
  virtual bool Next(Hypothesis* hypothesis) = 0;
  // Writes the source's counters and timings into the result: IdentifySummary tiers ..
  // hypotheses and IdentifyTimings up to search_ms are set, and the source's share of the
  // hypothesis time is added to the verify_ms the caller set.
  virtual void Report(IdentifySummary* summary, IdentifyTimings* timings) const = 0;
};

// The two stages joined: each hypothesis of `source` in turn through VerifyHypothesis
// (verify.h) until one is accepted. IdentifyStars is this with a QuadHypothesisSource; the
// result's indices are the caller's (StarField maps the ranks back).
IdentifyResult IdentifyFromSource(const StarField& field,
                                  HypothesisSource& source,
                                  const IdentifyOptions& options);

}  // namespace skyreg::identify_internal
