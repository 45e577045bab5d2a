// skyreg index build | info | selftest: the pattern index of blind identification.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "skyreg/blind/blind.h"
#include "skyreg/blind/pattern_index.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/command.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg::cli {
namespace {

Catalog LoadIndexCatalog(const std::string& path, const std::string& format) {
  if (path.empty()) return LoadDefaultCatalog();
  return LoadCatalogCached(path, ParseCatalogFormat(format));
}

// A star list of a random pointing through an independent pinhole (+ k1), as the selftest's
// true fields: brightest catalogue stars in the image with 0.3 mag of scatter in the order.
struct Field {
  std::vector<Eigen::Vector2d> uv;
  Eigen::Quaterniond cam_from_icrs;
  double focal_px = 0;
  int parity = 1;
};

Field MakeField(const Catalog& catalog, std::mt19937_64& rng, int width, int height, double fov_deg,
                double k1, int parity, int n_stars) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Eigen::Vector3d axis(gauss(rng), gauss(rng), gauss(rng));
  const Eigen::Quaterniond q(Eigen::AngleAxisd(uni(rng) * kTwoPi, axis.normalized()));
  Field field;
  field.cam_from_icrs = q;
  field.parity = parity;
  field.focal_px = 0.5 * std::max(width, height) / std::tan(0.5 * fov_deg * kDegToRad);
  const Eigen::Matrix3d rot = q.toRotationMatrix();
  const Eigen::Vector3d bore = rot.transpose() * Eigen::Vector3d::UnitZ();
  const double radius = std::atan(0.5 * std::hypot(width, height) / field.focal_px) * 1.1;
  std::vector<std::pair<double, Eigen::Vector2d>> stars;
  for (uint32_t j : catalog.Cone(std::atan2(bore.y(), bore.x()), std::asin(bore.z()),
                                 std::min(radius, kPi), 99)) {
    const double ra = catalog.ra_rad(j), dec = catalog.dec_rad(j);
    const Eigen::Vector3d d(std::cos(dec) * std::cos(ra), std::cos(dec) * std::sin(ra), std::sin(dec));
    const Eigen::Vector3d p = rot * d;
    if (p.z() <= 0) continue;
    const double xn = p.x() / p.z(), yn = p.y() / p.z(), r2 = xn * xn + yn * yn;
    const double u = 0.5 * (width - 1) + parity * field.focal_px * xn * (1 + k1 * r2);
    const double v = 0.5 * (height - 1) + field.focal_px * yn * (1 + k1 * r2);
    if (u < 0 || v < 0 || u > width - 1 || v > height - 1) continue;
    stars.push_back({catalog.mag(j) + 0.3 * gauss(rng), {u + 0.3 * gauss(rng), v + 0.3 * gauss(rng)}});
    if (stars.size() > 400) break;
  }
  std::sort(stars.begin(), stars.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (size_t i = 0; i < stars.size() && static_cast<int>(i) < n_stars; ++i)
    field.uv.push_back(stars[i].second);
  return field;
}

}  // namespace

void AddIndexCommand(CLI::App& app, int& exit_code) {
  CLI::App* idx = app.add_subcommand(
      "index", "Pattern index of blind identification: build, info, selftest (docs/blind.md)");
  idx->require_subcommand(1);

  struct BuildArgs {
    std::string catalog_path, format = "auto", out;
    PatternIndexBuildOptions options;
  };
  auto build_args = std::make_shared<BuildArgs>();
  CLI::App* build = idx->add_subcommand(
      "build", "Build a pattern index from a catalogue (4-star patterns, multi-scale, whole sky)");
  build->add_option("--catalog", build_args->catalog_path,
                    "Catalogue file (default: the KStars stars.dat of kstars-data)");
  build->add_option("--format", build_args->format,
                    "auto, kstars, kstars-binary, hip1, hip2, tycho2 or csv (default auto)");
  build->add_option("--fov-min-deg", build_args->options.fov_min_deg,
                    "Smallest field served, degrees across the longer image side (default 1)");
  build->add_option("--fov-max-deg", build_args->options.fov_max_deg,
                    "Largest field served, degrees (default 90)");
  build->add_option("--stars-per-cell", build_args->options.stars_per_cell,
                    "Brightest stars kept per equal-area cell of side fov/2 (default 5)");
  build->add_option("--neighbours", build_args->options.neighbours_per_star,
                    "Neighbours each star forms patterns with (default 6)");
  build->add_option("--out", build_args->out, "Index file to write (atomically)")->required();
  build->callback([build_args, &exit_code]() {
    build_args->options.Check();
    Stopwatch watch;
    const Catalog catalog = LoadIndexCatalog(build_args->catalog_path, build_args->format);
    BuildPatternIndex(catalog, build_args->options, build_args->out);
    const PatternIndex index = PatternIndex::Open(build_args->out);
    std::cout << index.Info().Report();
    std::printf("# built in %.2f s (catalogue load included)\n", watch.ElapsedMs() / 1000.0);
    exit_code = kExitOk;
  });

  auto info_path = std::make_shared<std::string>();
  CLI::App* info = idx->add_subcommand("info", "Describe a pattern index file (exit 2 if invalid)");
  info->add_option("INDEX", *info_path, "Pattern index file")->required();
  info->callback([info_path, &exit_code]() {
    Stopwatch watch;
    const PatternIndex index = PatternIndex::Open(*info_path);
    const double open_ms = watch.ElapsedMs();
    std::cout << index.Info().Report();
    std::printf("# opened in %.3f ms\n", open_ms);
    exit_code = kExitOk;
  });

  struct SelftestArgs {
    std::string catalog_path, format = "auto", index_path;
    int fields = 200;
    int random_fields = 1000;
    double fov_min_deg = 8, fov_max_deg = 60;
    double k1_max = 0.05;
    unsigned seed = 1;
    bool verbose = false;
    BlindOptions options;
  };
  auto st = std::make_shared<SelftestArgs>();
  CLI::App* selftest = idx->add_subcommand(
      "selftest",
      "Blind identification of simulated star lists (random pointing, roll, parity, focal, k1) "
      "and of random star fields; prints success, false solutions and time percentiles. Exit 1 "
      "if any false solution");
  selftest->add_option("--catalog", st->catalog_path, "Catalogue file (default: the default)");
  selftest->add_option("--format", st->format, "Catalogue format (default auto)");
  selftest->add_option("--index", st->index_path,
                       "Pattern index (default: the cached default index, built on first use)");
  selftest->add_option("--fields", st->fields, "Simulated sky fields (default 200)");
  selftest->add_option("--random-fields", st->random_fields,
                       "Random star fields, uniform positions (default 1000)");
  selftest->add_option("--fov-min-deg", st->fov_min_deg, "Smallest simulated field (default 8)");
  selftest->add_option("--fov-max-deg", st->fov_max_deg, "Largest simulated field (default 60)");
  selftest->add_option("--k1-max", st->k1_max, "Simulated |k1| at most (default 0.05)");
  selftest->add_option("--seed", st->seed, "Random seed (default 1)");
  selftest->add_flag("--verbose", st->verbose, "Print every field's result");
  selftest->add_option("--time-budget-ms", st->options.time_budget_ms,
                       "Per-field time budget (default none)");
  selftest->callback([st, &exit_code]() {
    const Catalog catalog = LoadIndexCatalog(st->catalog_path, st->format);
    const PatternIndex index =
        st->index_path.empty() ? OpenOrBuildDefaultIndex(catalog) : PatternIndex::Open(st->index_path);
    std::mt19937_64 rng(st->seed);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    const int width = 1600, height = 1200;
    std::vector<double> ms_ok, ms_all, ms_random;
    int solved = 0, wrong = 0, false_random = 0;
    for (int i = 0; i < st->fields; ++i) {
      const double fov = st->fov_min_deg * std::pow(st->fov_max_deg / st->fov_min_deg, uni(rng));
      const double k1 = fov > 30 ? st->k1_max * (2 * uni(rng) - 1) : 0.0;
      const int parity = uni(rng) < 0.5 ? 1 : -1;
      const Field f = MakeField(catalog, rng, width, height, fov, k1, parity, 40);
      const BlindResult r = IdentifyBlind(f.uv, width, height, index, catalog, st->options);
      ms_all.push_back(r.elapsed_ms);
      if (!r.identified) {
        std::printf("field %d fov %.2f k1 %+.3f parity %+d stars %zu: %s\n", i, fov, k1, parity,
                    f.uv.size(), r.BriefReport().c_str());
        continue;
      }
      const double err_arcsec = r.cam_from_icrs.angularDistance(f.cam_from_icrs) * kRadToArcsec;
      const double pixel_arcsec = kRadToArcsec / f.focal_px;
      if (err_arcsec > 5 * pixel_arcsec || r.parity != parity) {
        ++wrong;
        std::printf("field %d fov %.2f: WRONG (%.1f arcsec, parity %+d): %s\n", i, fov, err_arcsec,
                    r.parity, r.BriefReport().c_str());
      } else {
        ++solved;
        ms_ok.push_back(r.elapsed_ms);
      }
    }
    for (int i = 0; i < st->random_fields; ++i) {
      const double fov = st->fov_min_deg * std::pow(st->fov_max_deg / st->fov_min_deg, uni(rng));
      (void)fov;  // a random field has no scale; the range only varies the star count
      const int n = 10 + static_cast<int>(uni(rng) * 50);
      std::vector<Eigen::Vector2d> uv;
      for (int k = 0; k < n; ++k) uv.push_back({uni(rng) * (width - 1), uni(rng) * (height - 1)});
      const BlindResult r = IdentifyBlind(uv, width, height, index, catalog, st->options);
      ms_random.push_back(r.elapsed_ms);
      if (st->verbose) std::printf("random field %d, %d stars: %s\n", i, n, r.BriefReport().c_str());
      if (r.identified) {
        ++false_random;
        std::printf("random field %d: FALSE %s\n", i, r.BriefReport().c_str());
      }
    }
    auto pct = [](std::vector<double> v, double q) {
      if (v.empty()) return 0.0;
      std::sort(v.begin(), v.end());
      return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
    };
    std::printf("sky fields:    %d of %d identified, %d wrong (fov %.1f..%.1f deg, |k1| <= %.3f "
                "above 30 deg, both parities, 40 stars, %dx%d px)\n",
                solved, st->fields, wrong, st->fov_min_deg, st->fov_max_deg, st->k1_max, width, height);
    std::printf("  time identified: median %.2f ms, p90 %.2f ms, p99 %.2f ms, max %.2f ms\n",
                pct(ms_ok, 0.5), pct(ms_ok, 0.9), pct(ms_ok, 0.99), pct(ms_ok, 1.0));
    std::printf("  time all:        median %.2f ms, p99 %.2f ms\n", pct(ms_all, 0.5), pct(ms_all, 0.99));
    std::printf("random fields: %d false of %d (10..59 uniform stars)\n", false_random,
                st->random_fields);
    std::printf("  time: median %.2f ms, p99 %.2f ms, max %.2f ms\n", pct(ms_random, 0.5),
                pct(ms_random, 0.99), pct(ms_random, 1.0));
    exit_code = (wrong + false_random) > 0 ? kExitNotSolved : kExitOk;
  });
}

}  // namespace skyreg::cli
