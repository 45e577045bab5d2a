// skyreg/solve/sub_image.h: a part of the frame identified as an image of its own, and that
// identification carried back to the whole frame (stage 3, stages.h).
//
// CONTRACT
// What: the quads, rotations and matching of identify/ and the patterns of blind/ are
//   perspective, and over a fisheye's or a very wide lens's whole frame the image is far from
//   a pinhole; near the axis every projection nearly is one (r = f theta to first order). So
//   both candidate sources, when they must, identify a sub-image where a pinhole holds:
//    - HintedQuadSource, a fisheye: a virtual pinhole of the observed and predicted stars
//      within 50 deg of the nominal axis (hinted_source.cc);
//    - BlindIndexSource, a frame whose whole field finds nothing: a central square patch of
//      the detections, in the patch's own pixels (blind_source.cc).
//   A SubImage is the bookkeeping the two share: which of the frame's observed stars (and
//   reference stars) the sub-image's are. MapIdentificationToFrame carries the sub-image's
//   IdentifyResult back to the frame, so that the refinement (refine.cc GrowFromCentre,
//   ConsensusOfVerifiedPairs) and the report see one kind of identification whatever the
//   source identified on.
// Frames and units: pixels are 0-based, centre of the first pixel at (0, 0) (docs/
//   conventions.md); sub-image pixels are the sub-image's own (a patch's origin at its corner,
//   a virtual pinhole's principal point at its centre).
// Not here: choosing the sub-image's stars (by radius for a patch, by angle from the nominal
//   axis for the virtual pinhole) and the camera the frame takes from the sub-image's (a
//   patch's principal point moved by its origin; the fisheye's nominal with the focal scale
//   found): each source's own rule. The caller gives the sub-image -> frame pixel map,
//   `frame_px_from_sub_px`: a patch's translation by its origin; for the virtual pinhole, a
//   pixel's ray through the identified pinhole, imaged by the identified fisheye.
// Failure: an index outside its table is a broken invariant (InternalError).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "skyreg/identify/identify.h"

namespace skyreg {

struct SubImage {
  // The sub-image's observed star i is the frame's observed star observed_in_frame[i].
  std::vector<int> observed_in_frame;
  // The sub-image's reference star j is the frame's reference-map star reference_in_frame[j];
  // empty when the sub-image's identification names no reference-map stars (a blind patch: its
  // matches name catalogue stars, reference_index -1).
  std::vector<int> reference_in_frame;
};

// Carries `id`, made on `sub` (observed and reference indices into the sub-image's lists,
// pixels in the sub-image), to the frame whose observed stars are `frame_observed`: each
// match's and quad vertex's indices through sub's tables (negative indices, "none", stay), each
// match's predicted pixel through `frame_px_from_sub_px`, its residual against its frame
// observed star, and the matches sorted by observed index again (IdentifyResult::matches'
// order). The rotation, scale, parity, passes and summary are left as they are.
void MapIdentificationToFrame(
    const SubImage& sub,
    const std::vector<ObservedStar>& frame_observed,
    const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& frame_px_from_sub_px,
    IdentifyResult* id);

}  // namespace skyreg
