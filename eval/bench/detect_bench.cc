#include "eval/bench/detect_bench.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "eval/bench/floor_pass.h"
#include "eval/bench/peer.h"
#include "eval/bench/score.h"
#include "eval/testing/synthetic_field.h"
#include "skyreg/detect/detect.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/threads.h"
#include "skyreg/util/timer.h"

namespace skyreg::bench {
namespace {

namespace fs = std::filesystem;

struct Point {
  double u, v;
};

// For each truth star the nearest detection within radius (index or -1): MatchNearest.
std::vector<int> Match(const std::vector<testing::SyntheticStar>& truth,
                       const std::vector<Point>& found, int width, int height, double radius) {
  std::vector<Eigen::Vector2d> t, f;
  for (const testing::SyntheticStar& s : truth) t.emplace_back(s.u_px, s.v_px);
  for (const Point& p : found) f.emplace_back(p.u, p.v);
  return MatchNearest(t, f, width, height, radius);
}

}  // namespace

void DetectBenchOptions::Check() const {
  SKYREG_REQUIRE(width >= 64 && height >= 64 && width <= 100000 && height <= 100000,
                 "bench detect: frame size must be in [64, 100000], got " << width << " x " << height);
  SKYREG_REQUIRE(stars >= 1 && stars <= 10000000, "bench detect: --stars must be in [1, 1e7], got " << stars);
  SKYREG_REQUIRE(std::isfinite(min_snr) && std::isfinite(max_snr) && min_snr > 0 && max_snr >= min_snr,
                 "bench detect: SNR range must be 0 < min <= max, got " << min_snr << ".." << max_snr);
  SKYREG_REQUIRE(std::isfinite(threshold_sigma) && threshold_sigma > 0,
                 "bench detect: --threshold must be positive, got " << threshold_sigma);
  SKYREG_REQUIRE(!work_dir.empty(), "bench detect: no work directory");
}

DetectBenchResult RunDetectBench(const DetectBenchOptions& args,
                                 const std::function<void(const DetectBenchResult&)>& on_frame) {
  args.Check();
  DetectBenchResult out;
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
    // Reject if too close to an earlier star.
    std::vector<testing::SyntheticStar> last{truth.back()};
    std::vector<Point> earlier(placed.begin(), placed.end() - 1);
    if (!earlier.empty() && Match(last, earlier, args.width, args.height, 10.0)[0] >= 0) {
      truth.pop_back();
      placed.pop_back();
    }
  }
  out.width = args.width;
  out.height = args.height;
  out.stars = truth.size();
  out.fwhm_px = fwhm;
  out.background_e = field_options.background_e;
  out.read_noise_e = field_options.read_noise_e;
  if (on_frame) on_frame(out);
  const testing::SyntheticField field = testing::RenderField(field_options, truth);

  const fs::path frame = args.work_dir / "frame.fits";
  WriteFitsU16(frame, field.image, {{"BENCH", std::string("skyreg bench detect"), "synthetic"}});

  // The floor (floor_pass.h): the frame's pixels as the 16-bit values the file holds (rounded
  // and clipped as WriteFitsU16 does), summed as floats in one streaming pass.
  std::vector<uint16_t> raw(field.image.pixels.size());
  for (size_t i = 0; i < raw.size(); ++i) {
    raw[i] = static_cast<uint16_t>(std::clamp(std::lround(field.image.pixels[i]), 0L, 65535L));
  }

  DetectionOptions options;
  options.threshold_sigma = args.threshold_sigma;
  options.psf_fwhm_px = fwhm;
  options.gain_e_per_adu = field_options.gain_e_per_adu;
  options.num_threads = 1;
  DetectionResult ours = DetectStars(field.image, options);  // warm-up; its stars are scored
  out.threads[0] = 1;
  out.threads[1] = ResolveThreads(0, args.height);
  double floor_sum = StreamingFloorSum(raw.data(), raw.size(), out.threads[1]);  // warm-up
  std::vector<double> ours_runs[2], floor_runs[2], sep_runs, ratio_runs[2], floor_ratio_runs[2];
  nlohmann::json sep;
  auto run_floor = [&](int mode) {
    Stopwatch watch;
    floor_sum = StreamingFloorSum(raw.data(), raw.size(), out.threads[mode]);
    return watch.ElapsedMs();
  };
  auto run_ours = [&](int mode) {
    options.num_threads = out.threads[mode];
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
    sep = RunSep(args.python, args.work_dir, frame, fwhm / 2.3548200450309493, args.threshold_sigma, 1);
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
  for (int mode = 0; mode < 2; ++mode) {
    out.skyreg_ms[mode] = Median(ours_runs[mode]);
    out.ratio[mode] = Median(ratio_runs[mode]);
    out.floor_ms[mode] = Median(floor_runs[mode]);
    out.floor_ratio[mode] = Median(floor_ratio_runs[mode]);
  }
  out.floor_pixels = raw.size();
  out.floor_sum = floor_sum;
  out.runs = static_cast<int>(sep_runs.size());
  out.sep_ms = Median(sep_runs);
  out.sep_version = sep["sep_version"].get<std::string>();
  out.sep_last_extract_ms = sep["extract_ms"].get<double>();
  out.sep_last_winpos_ms = sep["winpos_ms"].get<double>();

  std::vector<Point> sep_points, our_points;
  for (size_t i = 0; i < sep["x"].size(); ++i) sep_points.push_back({sep["x"][i].get<double>(), sep["y"][i].get<double>()});
  for (const DetectedStar& s : ours.stars) our_points.push_back({s.u_px, s.v_px});
  const std::vector<int> our_match = Match(truth, our_points, args.width, args.height, 1.5);
  const std::vector<int> sep_match = Match(truth, sep_points, args.width, args.height, 1.5);

  // Completeness (SNR >= 10) and false detections (unmatched detections).
  auto false_count = [&](const std::vector<int>& match, size_t found) {
    std::vector<char> used(found, 0);
    for (int m : match)
      if (m >= 0) used[m] = 1;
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
  out.skyreg_detections = ours.stars.size();
  out.skyreg_false = false_count(our_match, our_points.size());
  out.skyreg_completeness_pct = 100.0 * ours_found / bright;
  out.sep_detections = sep_points.size();
  out.sep_false = false_count(sep_match, sep_points.size());
  out.sep_completeness_pct = 100.0 * sep_found / bright;

  // Centroid error per SNR bin against the Cramer-Rao bound (per-axis RMS).
  const double edges[] = {5, 10, 20, 50, 100, 200, 500, 1e9};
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
    DetectBenchBin bin;
    bin.snr_lo = edges[b];
    bin.snr_hi = edges[b + 1];
    bin.n = n;
    bin.crb_px = std::sqrt(crb2 / n);
    bin.skyreg_px = std::sqrt(ours2 / std::max(1, n_ours));
    bin.sep_px = std::sqrt(sep2 / std::max(1, n_sep));
    bin.n_skyreg = n_ours;
    bin.n_sep = n_sep;
    out.bins.push_back(bin);
  }
  out.skyreg_rms_snr20_px = std::sqrt(all_ours / std::max(1, all_n_ours));
  out.sep_rms_snr20_px = std::sqrt(all_sep / std::max(1, all_n_sep));
  return out;
}

}  // namespace skyreg::bench
