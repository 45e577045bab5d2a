// skyreg catalog info | cone: summary of a star catalogue and cone searches in it.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::cli {
namespace {

struct CatalogArgs {
  std::string catalog_path;  // empty: the default catalogue (through the cache)
  std::string format = "auto";
  bool json = false;
};

Catalog LoadFor(const CatalogArgs& args) {
  if (args.catalog_path.empty()) return LoadDefaultCatalog();
  return LoadCatalogCached(args.catalog_path, ParseCatalogFormat(args.format));
}

nlohmann::json InfoJson(const CatalogInfo& info) {
  return {{"path", info.path},
          {"format", std::string(CatalogFormatName(info.format))},
          {"source", info.source},
          {"mag_band", info.mag_band},
          {"star_count", info.star_count},
          {"mag_min", info.mag_min},
          {"mag_max", info.mag_max},
          {"epoch_min_jyear", info.epoch_min_jyear},
          {"epoch_max_jyear", info.epoch_max_jyear},
          {"with_proper_motion", info.with_proper_motion},
          {"with_parallax", info.with_parallax},
          {"cache_status", info.cache_status},
          {"load_ms", info.load_ms}};
}

// NaN and infinities are not JSON numbers: write null.
nlohmann::json Number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

nlohmann::json StarJson(const Star& s, uint32_t index, double distance_deg) {
  return {{"index", index},
          {"id", s.id},
          {"name", s.name},
          {"source", s.source},
          {"ra_deg", s.ra_rad * kRadToDeg},
          {"dec_deg", s.dec_rad * kRadToDeg},
          {"epoch_jyear", s.epoch_jyear},
          {"mag", s.mag},
          {"color_bv", Number(s.color_bv)},
          {"pmra_masyr", s.pmra_masyr},
          {"pmdec_masyr", s.pmdec_masyr},
          {"parallax_mas", s.parallax_mas},
          {"has_proper_motion", s.has_proper_motion},
          {"has_parallax", s.has_parallax},
          {"distance_deg", distance_deg}};
}

void AddCatalogOptions(CLI::App* sub, CatalogArgs& args) {
  CLI::Option* catalog = sub->add_option("--catalog", args.catalog_path,
                  "Catalogue file, or a directory of Stellarium stars_*.cat files or of "
                  "astrometry.net index files (default: the KStars stars.dat of kstars-data)")
      ->check(NonEmpty());
  // --format describes the --catalog file: alone it would be silently ignored, so it needs one.
  sub->add_option("--format", args.format,
                  "Format of the --catalog file: auto, kstars, kstars-binary, hip1, hip2, tycho2, "
                  "csv, stellarium or anindex (default auto)")
      ->needs(catalog);
  sub->add_flag("--json", args.json, "Print JSON instead of text");
}

}  // namespace

void AddCatalogCommand(CLI::App& app, int& exit_code) {
  CLI::App* cat = app.add_subcommand("catalog", "Star catalogue: summary and cone searches");
  cat->require_subcommand(1);

  auto info_args = std::make_shared<CatalogArgs>();
  CLI::App* info = cat->add_subcommand("info", "Summary of a catalogue (count, magnitudes, epoch)");
  AddCatalogOptions(info, *info_args);
  info->callback([info_args, &exit_code]() {
    const Catalog catalog = LoadFor(*info_args);
    const CatalogInfo ci = catalog.Info();
    if (info_args->json) {
      std::cout << InfoJson(ci).dump(2) << "\n";
    } else {
      std::printf("path:            %s\n", ci.path.c_str());
      std::printf("format:          %s\n", std::string(CatalogFormatName(ci.format)).c_str());
      std::printf("source:          %s\n", ci.source.c_str());
      std::printf("stars:           %zu\n", ci.star_count);
      std::printf("magnitude:       %s %.2f .. %.2f\n", ci.mag_band.c_str(), ci.mag_min,
                  ci.mag_max);
      std::printf("epoch:           J%.2f .. J%.2f (ICRS)\n", ci.epoch_min_jyear,
                  ci.epoch_max_jyear);
      std::printf("proper motion:   %zu stars\n", ci.with_proper_motion);
      std::printf("parallax:        %zu stars\n", ci.with_parallax);
      std::printf("cache:           %s\n", ci.cache_status.empty() ? "-" : ci.cache_status.c_str());
      std::printf("load time:       %.1f ms\n", ci.load_ms);
    }
    exit_code = kExitOk;
  });

  struct ConeArgs {
    CatalogArgs catalog;
    double ra_deg = 0, dec_deg = 0, radius_deg = 0;
    double mag_max = 99;
    size_t limit = 0;
  };
  auto cone_args = std::make_shared<ConeArgs>();
  CLI::App* cone = cat->add_subcommand(
      "cone", "Stars within a radius of an ICRS position, brightest first");
  cone->add_option("--ra-deg", cone_args->ra_deg, "Cone centre right ascension, ICRS, degrees")
      ->required()
      ->check(FiniteIn(0, 360));
  cone->add_option("--dec-deg", cone_args->dec_deg, "Cone centre declination, ICRS, degrees")
      ->required()
      ->check(FiniteIn(-90.0, 90.0));
  cone->add_option("--radius-deg", cone_args->radius_deg, "Cone radius, degrees")
      ->required()
      ->check(FiniteIn(0.0, 180.0));
  cone->add_option("--mag-max", cone_args->mag_max, "Faintest magnitude to list (default 99)")
      ->check(FiniteIn(-30, 99));
  cone->add_option("--limit", cone_args->limit, "List at most this many stars (0: all)")
      ->check(Count());
  AddCatalogOptions(cone, cone_args->catalog);
  cone->callback([cone_args, &exit_code]() {
    const ConeArgs& a = *cone_args;
    const Catalog catalog = LoadFor(a.catalog);
    const double ra = a.ra_deg * kDegToRad, dec = a.dec_deg * kDegToRad;
    std::vector<uint32_t> hits = catalog.Cone(ra, dec, a.radius_deg * kDegToRad, a.mag_max);
    if (a.limit > 0 && hits.size() > a.limit) hits.resize(a.limit);
    auto distance_deg = [&](const Star& s) {
      const double c = std::sin(dec) * std::sin(s.dec_rad) +
                       std::cos(dec) * std::cos(s.dec_rad) * std::cos(s.ra_rad - ra);
      return std::acos(std::clamp(c, -1.0, 1.0)) * kRadToDeg;
    };
    if (a.catalog.json) {
      nlohmann::json stars = nlohmann::json::array();
      for (uint32_t i : hits) stars.push_back(StarJson(catalog[i], i, distance_deg(catalog[i])));
      std::cout << stars.dump(2) << "\n";
    } else {
      std::printf("%-16s %-18s %11s %11s %7s %6s %8s\n", "id", "name", "ra_deg", "dec_deg", "mag",
                  "B-V", "dist_deg");
      for (uint32_t i : hits) {
        const Star& s = catalog[i];
        std::printf("%-16s %-18s %11.6f %+11.6f %7.2f %6.2f %8.4f\n", s.id.c_str(), s.name.c_str(),
                    s.ra_rad * kRadToDeg, s.dec_rad * kRadToDeg, s.mag, s.color_bv,
                    distance_deg(s));
      }
      std::printf("# %zu stars, %s\n", hits.size(), catalog.Info().BriefReport().c_str());
    }
    exit_code = hits.empty() ? kExitNotSolved : kExitOk;
  });
}

}  // namespace skyreg::cli
