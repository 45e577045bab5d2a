// skyreg/solve/blind_source.h: the blind candidate source (stage 3 without hints).
//
// Wraps blind identification (blind/blind.h: a memory-mapped pattern index over the whole
// sky, unknown position, roll, focal length within a range, parity and distortion) behind the
// CandidateSource interface, so the rest of the solve (re-match, calibration, WCS, outputs) is
// the same as for a hinted image. The first camera it returns is attitude + pinhole + k1 with
// the principal point at the image centre; in a horizontal world (site and time known) the
// attitude is carried from ICRS to ENU with the frame's best local rotation.
#pragma once

#include <memory>

#include "skyreg/blind/blind.h"
#include "skyreg/blind/pattern_index.h"
#include "skyreg/solve/stages.h"

namespace skyreg {

class BlindIndexSource final : public CandidateSource {
 public:
  // `index` must outlive the source and be built from the catalogue the solve uses.
  explicit BlindIndexSource(const PatternIndex& index, BlindOptions options = {})
      : index_(index), options_(options) {}
  std::string_view name() const override { return "blind-index"; }
  std::vector<std::string> Warnings() const override {
    if (index_.Info().cache_status.empty()) return {};
    return {"pattern index " + index_.Info().cache_status};
  }
  FirstSolution FindFirstSolution(const CandidateInput& input) override;
  // The blind identification of the last call (figures for the report), as blind/ made it: one
  // made on a central patch has its matches' indices and pixels in the patch (sub_image.h;
  // FindFirstSolution's identification carries them in the frame).
  const BlindResult& last() const { return last_; }

 private:
  const PatternIndex& index_;
  BlindOptions options_;
  BlindResult last_;
};

// The default pattern index of `catalog` (built and cached on first use, pattern_index.h),
// opened once per thread (an index's lookup scratch is per thread) and kept for the thread's
// life; reopened when the catalogue changes.
const PatternIndex& DefaultIndexForThread(const Catalog& catalog);

}  // namespace skyreg
