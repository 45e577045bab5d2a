// `skyreg bench detect`: speed and centroid accuracy of skyreg's star detection against SEP and
// against the floor, in one run (eval/bench/detect_bench.h RunDetectBench; this file parses
// and prints). Prints the time ratio, completeness, and the centroid error per SNR bin against
// the Cramer-Rao bound, and the detection time against one streaming pass over the frame's
// 16-bit pixels on as many threads (issue 24 section 1).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "eval/bench/detect_bench.h"
#include "eval/cli/eval_command.h"

namespace skyreg::cli {
namespace {

namespace fs = std::filesystem;

struct BenchArgs : bench::DetectBenchOptions {
  std::string keep_dir;
};

void RunBench(const BenchArgs& args, int& exit_code) {
  const fs::path dir = args.keep_dir.empty()
                           ? fs::temp_directory_path() / ("skyreg_bench_detect_" + std::to_string(getpid()))
                           : fs::path(args.keep_dir);
  fs::create_directories(dir);
  bench::DetectBenchOptions options = args;
  options.work_dir = dir;
  const bench::DetectBenchResult r = bench::RunDetectBench(options, [&](const bench::DetectBenchResult& f) {
    std::cout << "skyreg bench detect: rendering " << f.width << " x " << f.height << " 16-bit frame, "
              << f.stars << " stars, SNR " << args.min_snr << "-" << args.max_snr << ", PSF FWHM " << f.fwhm_px
              << " px, sky " << f.background_e << " e-, read noise " << f.read_noise_e << " e-" << std::endl;
  });
  std::cout << std::fixed << std::setprecision(1);
  std::cout << "\n                         time_ms  detections  false  completeness(SNR>=10)\n";
  std::cout << "skyreg (1 thread)     " << std::setw(10) << r.skyreg_ms[0] << std::setw(12)
            << r.skyreg_detections << std::setw(7) << r.skyreg_false << std::setw(12) << std::setprecision(2)
            << r.skyreg_completeness_pct << " %\n"
            << std::setprecision(1);
  std::cout << "skyreg (" << r.threads[1] << " threads)    " << std::setw(10) << r.skyreg_ms[1] << "\n";
  std::cout << "SEP " << r.sep_version << " (1 thread)  " << std::setw(10) << r.sep_ms << std::setw(12)
            << r.sep_detections << std::setw(7) << r.sep_false << std::setw(12) << std::setprecision(2)
            << r.sep_completeness_pct << " %   (last run: Background+extract " << std::setprecision(1)
            << r.sep_last_extract_ms << " ms, winpos " << r.sep_last_winpos_ms << " ms)\n";
  std::cout << "times: medians of " << r.runs << " alternating runs (skyreg warmed up once)\n";
  std::cout << std::setprecision(2) << "speed ratio SEP / skyreg (median of the per-run pairs): "
            << r.ratio[0] << "x on 1 thread, " << r.ratio[1] << "x on " << r.threads[1]
            << " threads (target >= 2x on 1 thread)\n";
  std::cout << "floor (one streaming pass over the " << r.floor_pixels
            << " 16-bit pixels, converted to float and summed; sum " << std::setprecision(0)
            << r.floor_sum << "): " << std::setprecision(2) << r.floor_ms[0] << " ms on 1 thread, "
            << r.floor_ms[1] << " ms on " << r.threads[1] << " threads\n"
            << "detection / floor (median of the per-run pairs): " << std::setprecision(1)
            << r.floor_ratio[0] << "x on 1 thread, " << r.floor_ratio[1] << "x on " << r.threads[1]
            << " threads (target <= 10x, issue 24)\n";
  std::cout << "\ncentroid error vs truth, per-axis RMS in px (stars matched by each method):\n"
            << "   SNR bin      n     CRB    skyreg  /CRB   SEP winpos  /CRB   n_sk  n_sep\n";
  for (const bench::DetectBenchBin& b : r.bins) {
    std::cout << std::setprecision(0) << std::setw(6) << b.snr_lo << "-" << std::left << std::setw(6)
              << (b.snr_hi > 1e8 ? std::string("inf") : std::to_string(int(b.snr_hi))) << std::right
              << std::setw(5) << b.n << std::setprecision(4) << std::setw(9) << b.crb_px << std::setw(9)
              << b.skyreg_px << std::setprecision(2) << std::setw(6) << b.skyreg_px / b.crb_px
              << std::setprecision(4) << std::setw(11) << b.sep_px << std::setprecision(2) << std::setw(7)
              << b.sep_px / b.crb_px << std::setw(7) << b.n_skyreg << std::setw(7) << b.n_sep << "\n";
  }
  std::cout << std::setprecision(4) << "SNR >= 20 overall RMS: skyreg " << r.skyreg_rms_snr20_px
            << " px, SEP winpos " << r.sep_rms_snr20_px << " px\n";
  if (args.keep_dir.empty()) fs::remove_all(dir);
  exit_code = kExitOk;
}

}  // namespace

void AddBenchDetectCommand(CLI::App& app, int& exit_code) {
  CLI::App* bench = BenchCommand(app);
  auto args = std::make_shared<BenchArgs>();
  CLI::App* sub = bench->add_subcommand(
      "detect",
      "Star detection vs SEP and vs the floor (one streaming pass over the 16-bit pixels) on a "
      "synthetic 4608 x 3702 16-bit frame with truth");
  sub->add_option("--width", args->width)->capture_default_str();
  sub->add_option("--height", args->height)->capture_default_str();
  sub->add_option("--stars", args->stars)->capture_default_str();
  sub->add_option("--max-snr", args->max_snr)->capture_default_str();
  sub->add_option("--threshold", args->threshold_sigma)->capture_default_str();
  sub->add_option("--reps", args->reps, "Timing runs of each tool, alternating (medians are reported)")->capture_default_str();
  sub->add_option("--seed", args->seed)->capture_default_str();
  sub->add_option("--python", args->python, "Python with numpy, astropy, sep")->capture_default_str();
  sub->add_option("--keep", args->keep_dir, "Keep the frame and SEP output in this directory");
  sub->callback([args, &exit_code]() { RunBench(*args, exit_code); });
}

}  // namespace skyreg::cli
