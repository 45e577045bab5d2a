// `skyreg bench detect`: speed and centroid accuracy of skyreg's star detection against SEP
// (python3-sep: sep.Background, sep.extract with the same matched filter and threshold, then
// sep.winpos) on one synthetic 16-bit frame with known truth, in one run. Prints the time
// ratio, completeness, and the centroid error per SNR bin against the Cramer-Rao bound; and,
// in the same runs, the detection time against the floor: one streaming pass over the frame's
// 16-bit pixels on as many threads (eval/bench/floor_pass.h, issue 24 section 1).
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

#include "eval/bench/floor_pass.h"
#include "eval/bench/peer.h"
#include "eval/bench/score.h"
#include "eval/cli/eval_command.h"
#include "eval/testing/synthetic_field.h"
#include "skyreg/detect/detect.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/threads.h"
#include "skyreg/util/timer.h"

namespace skyreg::cli {
namespace {

namespace fs = std::filesystem;

struct BenchArgs {
  int width = 4608;
  int height = 3702;
  int stars = 4000;
  double min_snr = 5.0;
  double max_snr = 500.0;  // brighter stars saturate 16 bits at this background
  double threshold_sigma = 5.0;
  int reps = 3;
  uint32_t seed = 42;
  std::string python = "/usr/bin/python3";
  std::string keep_dir;
};

struct Point {
  double u, v;
};

// For each truth star the nearest detection within radius (index or -1): bench::MatchNearest.
std::vector<int> Match(const std::vector<testing::SyntheticStar>& truth,
                       const std::vector<Point>& found, int width, int height, double radius) {
  std::vector<Eigen::Vector2d> t, f;
  for (const testing::SyntheticStar& s : truth) t.emplace_back(s.u_px, s.v_px);
  for (const Point& p : found) f.emplace_back(p.u, p.v);
  return bench::MatchNearest(t, f, width, height, radius);
}

void RunBench(const BenchArgs& args, int& exit_code) {
  testing::SyntheticFieldOptions field_options;
  field_options.width = args.width;
  field_options.height = args.height;
  field_options.seed = args.seed;
  const double sigma_psf = field_options.psf_sigma_px;
  // FWHM of the pixel-integrated PSF, the width both detectors are told.
  const double fwhm = 2.3548200450309493 * std::sqrt(sigma_psf * sigma_psf + 1.0 / 12.0);

  // Isolated stars (>= 10 px apart), log-uniform in SNR.
  std::mt19937_64 rng(args.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<testing::SyntheticStar> truth;
  const double flux_lo = testing::FluxForSnr(args.min_snr, field_options);
  const double flux_hi = testing::FluxForSnr(args.max_snr, field_options);
  std::vector<Point> placed;
  for (int attempts = 0; static_cast<int>(truth.size()) < args.stars && attempts < args.stars * 20;
       ++attempts) {
    const double u = 8 + unit(rng) * (args.width - 16), v = 8 + unit(rng) * (args.height - 16);
    placed.push_back({u, v});
    truth.push_back({u, v, flux_lo * std::pow(flux_hi / flux_lo, unit(rng))});
    // Reject if too close to an earlier star (checked below by a quadratic-free hash).
    std::vector<testing::SyntheticStar> last{truth.back()};
    std::vector<Point> earlier(placed.begin(), placed.end() - 1);
    if (!earlier.empty() && Match(last, earlier, args.width, args.height, 10.0)[0] >= 0) {
      truth.pop_back();
      placed.pop_back();
    }
  }
  std::cout << "skyreg bench detect: rendering " << args.width << " x " << args.height
            << " 16-bit frame, " << truth.size() << " stars, SNR " << args.min_snr << "-"
            << args.max_snr << ", PSF FWHM " << fwhm << " px, sky " << field_options.background_e
            << " e-, read noise " << field_options.read_noise_e << " e-" << std::endl;
  const testing::SyntheticField field = testing::RenderField(field_options, truth);

  const fs::path dir = args.keep_dir.empty()
                           ? fs::temp_directory_path() / ("skyreg_bench_detect_" + std::to_string(getpid()))
                           : fs::path(args.keep_dir);
  fs::create_directories(dir);
  const fs::path frame = dir / "frame.fits";
  WriteFitsU16(frame, field.image, {{"BENCH", std::string("skyreg bench detect"), "synthetic"}});

  // The floor (eval/bench/floor_pass.h): the frame's pixels as the 16-bit values the file
  // holds (rounded and clipped as WriteFitsU16 does), summed as floats in one streaming pass.
  std::vector<uint16_t> raw(field.image.pixels.size());
  for (size_t i = 0; i < raw.size(); ++i) {
    raw[i] = static_cast<uint16_t>(std::clamp(std::lround(field.image.pixels[i]), 0L, 65535L));
  }

  // skyreg (1 thread, then all threads), each beside the floor pass on as many threads, and SEP
  // (one Python process per run, its own in-process time of Background + extract + winpos)
  // timed ALTERNATELY, reps runs each (even runs skyreg and the floor first, the floor before
  // skyreg; odd runs SEP first, skyreg before the floor), after one untimed warm-up of skyreg
  // and of the floor; the ratios are the medians of the per-run pairs, the times the medians
  // of the runs.
  DetectionOptions options;
  options.threshold_sigma = args.threshold_sigma;
  options.psf_fwhm_px = fwhm;
  options.gain_e_per_adu = field_options.gain_e_per_adu;
  options.num_threads = 1;
  DetectionResult ours = DetectStars(field.image, options);  // warm-up; its stars are scored
  const int threads_used[2] = {1, ResolveThreads(0, args.height)};
  double floor_sum = bench::StreamingFloorSum(raw.data(), raw.size(), threads_used[1]);  // warm-up
  std::vector<double> ours_runs[2], floor_runs[2], sep_runs, ratio_runs[2], floor_ratio_runs[2];
  nlohmann::json sep;
  auto run_floor = [&](int mode) {
    Stopwatch watch;
    floor_sum = bench::StreamingFloorSum(raw.data(), raw.size(), threads_used[mode]);
    return watch.ElapsedMs();
  };
  auto run_ours = [&](int mode) {
    options.num_threads = threads_used[mode];
    const DetectionResult r = DetectStars(field.image, options);
    return r.summary.time_total_ms;
  };
  for (int rep = 0; rep < std::max(1, args.reps); ++rep) {
    double ms[2] = {0, 0}, floor_ms[2] = {0, 0};
    auto run_both = [&]() {
      for (int mode = 0; mode < 2; ++mode) {
        if (rep % 2 == 0) floor_ms[mode] = run_floor(mode);
        ms[mode] = run_ours(mode);
        if (rep % 2 == 1) floor_ms[mode] = run_floor(mode);
      }
    };
    if (rep % 2 == 0) run_both();
    sep = bench::RunSep(args.python, dir, frame, fwhm / 2.3548200450309493, args.threshold_sigma, 1);
    const double sep_ms = sep["extract_ms"].get<double>() + sep["winpos_ms"].get<double>();
    if (rep % 2 == 1) run_both();
    sep_runs.push_back(sep_ms);
    for (int mode = 0; mode < 2; ++mode) {
      ours_runs[mode].push_back(ms[mode]);
      floor_runs[mode].push_back(floor_ms[mode]);
      ratio_runs[mode].push_back(sep_ms / ms[mode]);
      floor_ratio_runs[mode].push_back(ms[mode] / floor_ms[mode]);
    }
  }
  const double ours_ms[2] = {bench::Median(ours_runs[0]), bench::Median(ours_runs[1])};
  const double ratio[2] = {bench::Median(ratio_runs[0]), bench::Median(ratio_runs[1])};
  const double floor_ms[2] = {bench::Median(floor_runs[0]), bench::Median(floor_runs[1])};
  const double floor_ratio[2] = {bench::Median(floor_ratio_runs[0]),
                                 bench::Median(floor_ratio_runs[1])};
  std::vector<Point> sep_points, sep_iso, our_points;
  for (size_t i = 0; i < sep["x"].size(); ++i) {
    sep_points.push_back({sep["x"][i].get<double>(), sep["y"][i].get<double>()});
    sep_iso.push_back({sep["x_iso"][i].get<double>(), sep["y_iso"][i].get<double>()});
  }
  for (const DetectedStar& s : ours.stars) our_points.push_back({s.u_px, s.v_px});
  const std::vector<int> our_match = Match(truth, our_points, args.width, args.height, 1.5);
  const std::vector<int> sep_match = Match(truth, sep_points, args.width, args.height, 1.5);

  // Completeness (SNR >= 10) and false detections (unmatched detections).
  auto false_count = [&](const std::vector<int>& match, size_t found) {
    std::vector<char> used(found, 0);
    for (int m : match) if (m >= 0) used[m] = 1;
    return static_cast<int>(std::count(used.begin(), used.end(), 0));
  };
  int bright = 0, ours_found = 0, sep_found = 0;
  std::vector<double> snr(truth.size());
  for (size_t t = 0; t < truth.size(); ++t) {
    snr[t] = testing::OptimalSnr(truth[t].flux_e, truth[t].u_px, truth[t].v_px, field_options);
    if (snr[t] < 10) continue;
    ++bright;
    ours_found += our_match[t] >= 0;
    sep_found += sep_match[t] >= 0;
  }
  const double sep_ms = bench::Median(sep_runs);
  std::cout << std::fixed << std::setprecision(1);
  std::cout << "\n                         time_ms  detections  false  completeness(SNR>=10)\n";
  std::cout << "skyreg (1 thread)     " << std::setw(10) << ours_ms[0] << std::setw(12)
            << ours.stars.size() << std::setw(7) << false_count(our_match, our_points.size())
            << std::setw(12) << std::setprecision(2) << 100.0 * ours_found / bright << " %\n"
            << std::setprecision(1);
  std::cout << "skyreg (" << threads_used[1] << " threads)    " << std::setw(10) << ours_ms[1] << "\n";
  std::cout << "SEP " << sep["sep_version"].get<std::string>() << " (1 thread)  " << std::setw(10)
            << sep_ms << std::setw(12) << sep_points.size() << std::setw(7)
            << false_count(sep_match, sep_points.size()) << std::setw(12) << std::setprecision(2)
            << 100.0 * sep_found / bright << " %   (last run: Background+extract "
            << std::setprecision(1) << sep["extract_ms"].get<double>() << " ms, winpos "
            << sep["winpos_ms"].get<double>() << " ms)\n";
  std::cout << "times: medians of " << sep_runs.size() << " alternating runs (skyreg warmed up once)\n";
  std::cout << std::setprecision(2) << "speed ratio SEP / skyreg (median of the per-run pairs): "
            << ratio[0] << "x on 1 thread, " << ratio[1] << "x on " << threads_used[1]
            << " threads (target >= 2x on 1 thread)\n";
  std::cout << "floor (one streaming pass over the " << raw.size()
            << " 16-bit pixels, converted to float and summed; sum " << std::setprecision(0)
            << floor_sum << "): " << std::setprecision(2) << floor_ms[0] << " ms on 1 thread, "
            << floor_ms[1] << " ms on " << threads_used[1] << " threads\n"
            << "detection / floor (median of the per-run pairs): " << std::setprecision(1)
            << floor_ratio[0] << "x on 1 thread, " << floor_ratio[1] << "x on " << threads_used[1]
            << " threads (target <= 10x, issue 24)\n";

  // Centroid error per SNR bin against the Cramer-Rao bound (per-axis RMS).
  const double edges[] = {5, 10, 20, 50, 100, 200, 500, 1e9};
  std::cout << "\ncentroid error vs truth, per-axis RMS in px (stars matched by each method):\n"
            << "   SNR bin      n     CRB    skyreg  /CRB   SEP winpos  /CRB   n_sk  n_sep\n";
  double all_ours = 0, all_sep = 0;
  int all_n_ours = 0, all_n_sep = 0;
  for (size_t b = 0; b + 1 < std::size(edges); ++b) {
    double crb2 = 0, ours2 = 0, sep2 = 0;
    int n = 0, n_ours = 0, n_sep = 0;
    for (size_t t = 0; t < truth.size(); ++t) {
      if (snr[t] < edges[b] || snr[t] >= edges[b + 1]) continue;
      ++n;
      const testing::PositionCrb crb =
          testing::CentroidCrb(truth[t].flux_e, truth[t].u_px, truth[t].v_px, field_options);
      crb2 += 0.5 * (crb.sigma_u_px * crb.sigma_u_px + crb.sigma_v_px * crb.sigma_v_px);
      if (our_match[t] >= 0) {
        const Point& p = our_points[our_match[t]];
        ours2 += 0.5 * (std::pow(p.u - truth[t].u_px, 2) + std::pow(p.v - truth[t].v_px, 2));
        ++n_ours;
      }
      if (sep_match[t] >= 0) {
        const Point& p = sep_points[sep_match[t]];
        sep2 += 0.5 * (std::pow(p.u - truth[t].u_px, 2) + std::pow(p.v - truth[t].v_px, 2));
        ++n_sep;
      }
    }
    if (n == 0) continue;
    if (edges[b] >= 20) {
      all_ours += ours2;
      all_sep += sep2;
      all_n_ours += n_ours;
      all_n_sep += n_sep;
    }
    const double crb = std::sqrt(crb2 / n);
    const double o = std::sqrt(ours2 / std::max(1, n_ours)), s = std::sqrt(sep2 / std::max(1, n_sep));
    std::cout << std::setprecision(0) << std::setw(6) << edges[b] << "-" << std::left << std::setw(6)
              << (edges[b + 1] > 1e8 ? std::string("inf") : std::to_string(int(edges[b + 1])))
              << std::right << std::setw(5) << n << std::setprecision(4) << std::setw(9) << crb
              << std::setw(9) << o << std::setprecision(2) << std::setw(6) << o / crb
              << std::setprecision(4) << std::setw(11) << s << std::setprecision(2) << std::setw(7)
              << s / crb << std::setw(7) << n_ours << std::setw(7) << n_sep << "\n";
  }
  std::cout << std::setprecision(4) << "SNR >= 20 overall RMS: skyreg "
            << std::sqrt(all_ours / std::max(1, all_n_ours)) << " px, SEP winpos "
            << std::sqrt(all_sep / std::max(1, all_n_sep)) << " px\n";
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
