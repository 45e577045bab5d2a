#include "skyreg/solve/sub_image.h"

#include <algorithm>

#include "skyreg/util/error.h"

namespace skyreg {
namespace {

// `index` (into a sub-image list of `table.size()`) as the frame's index; "none" (< 0) stays.
int InFrame(const std::vector<int>& table, int index, const char* what) {
  if (index < 0) return index;
  SKYREG_CHECK(
      index < static_cast<int>(table.size()),
      "sub-image " << what << " index " << index << " outside its table of " << table.size());
  return table[index];
}

}  // namespace

void MapIdentificationToFrame(
    const SubImage& sub,
    const std::vector<ObservedStar>& frame_observed,
    const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& frame_px_from_sub_px,
    IdentifyResult* id) {
  for (IdentifyMatch& m : id->matches) {
    m.observed_index = InFrame(sub.observed_in_frame, m.observed_index, "observed");
    SKYREG_CHECK(
        m.observed_index >= 0 && m.observed_index < static_cast<int>(frame_observed.size()),
        "a match's observed index " << m.observed_index << " is not one of the frame's "
                                    << frame_observed.size() << " stars");
    m.reference_index = InFrame(sub.reference_in_frame, m.reference_index, "reference");
    m.predicted_uv_px = frame_px_from_sub_px(m.predicted_uv_px);
    m.residual_px = (m.predicted_uv_px - frame_observed[m.observed_index].uv_px).norm();
  }
  std::sort(
      id->matches.begin(), id->matches.end(), [](const IdentifyMatch& a, const IdentifyMatch& b) {
        return a.observed_index < b.observed_index;
      });
  for (int& v : id->quad.observed) v = InFrame(sub.observed_in_frame, v, "quad observed");
  for (int& v : id->quad.reference) v = InFrame(sub.reference_in_frame, v, "quad reference");
}

}  // namespace skyreg
