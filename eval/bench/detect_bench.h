// skyreg/bench/detect_bench.h: the `skyreg bench detect` run (issue 13: against SEP; issue 24
// section 1: against the floor), as a library call the CLI only prints.
//
// One synthetic 16-bit frame with known truth (eval/testing/synthetic_field.h: isolated stars,
// >= 10 px apart, log-uniform in SNR) is written as FITS and detected by skyreg (1 thread, then
// all threads), each beside the floor pass on as many threads (floor_pass.h: one streaming
// pass over the frame's 16-bit pixels), and by SEP (python3-sep: sep.Background, sep.extract
// with the same matched filter and threshold, then sep.winpos; one Python process per run, its
// own in-process time), ALTERNATELY, `reps` runs each (even runs skyreg and the floor first, the
// floor before skyreg; odd runs SEP first, skyreg before the floor), after one untimed warm-up
// of skyreg and of the floor. Ratios are the medians of the per-run pairs, times the medians of
// the runs. Scored against the truth: completeness at SNR >= 10, false detections, and the
// centroid error per SNR bin against the Cramer-Rao bound.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace skyreg::bench {

struct DetectBenchOptions {
  int width = 4608;
  int height = 3702;
  int stars = 4000;
  double min_snr = 5.0;
  double max_snr = 500.0;  // brighter stars saturate 16 bits at this background
  double threshold_sigma = 5.0;
  int reps = 3;
  uint32_t seed = 42;
  std::string python = "/usr/bin/python3";
  std::filesystem::path work_dir;  // the frame and SEP's output (must exist)
  void Check() const;              // throws InputError naming the field
};

// The centroid error of one SNR bin [snr_lo, snr_hi), per-axis RMS in pixels.
struct DetectBenchBin {
  double snr_lo = 0, snr_hi = 0;  // snr_hi > 1e8: no upper edge
  int n = 0;                      // truth stars in the bin
  double crb_px = 0;              // the Cramer-Rao bound
  double skyreg_px = 0, sep_px = 0;
  int n_skyreg = 0, n_sep = 0;    // stars each matched
};

struct DetectBenchResult {
  // The frame.
  int width = 0, height = 0;
  size_t stars = 0;  // placed
  double fwhm_px = 0, background_e = 0, read_noise_e = 0;
  // skyreg: [0] 1 thread, [1] all threads (threads[1] of them).
  int threads[2] = {1, 1};
  double skyreg_ms[2] = {0, 0};
  size_t skyreg_detections = 0;  // of the warm-up run (1 thread), the one scored
  int skyreg_false = 0;
  double skyreg_completeness_pct = 0;  // SNR >= 10
  // SEP (its last run is the one scored).
  std::string sep_version;
  double sep_ms = 0;
  double sep_last_extract_ms = 0, sep_last_winpos_ms = 0;
  size_t sep_detections = 0;
  int sep_false = 0;
  double sep_completeness_pct = 0;
  int runs = 0;
  double ratio[2] = {0, 0};  // SEP / skyreg per mode
  // The floor.
  size_t floor_pixels = 0;
  double floor_sum = 0;
  double floor_ms[2] = {0, 0};
  double floor_ratio[2] = {0, 0};  // detection / floor per mode
  std::vector<DetectBenchBin> bins;  // the bins holding truth stars
  double skyreg_rms_snr20_px = 0, sep_rms_snr20_px = 0;  // all matched stars of SNR >= 20
};

// The run (see the header comment). `on_frame` (optional) is called once the frame is rendered,
// with the frame's fields of the result set.
DetectBenchResult RunDetectBench(const DetectBenchOptions& options,
                                 const std::function<void(const DetectBenchResult&)>& on_frame = {});

}  // namespace skyreg::bench
