#include "skyreg/solve/catalog_depth.h"

#include <cmath>
#include <map>
#include <mutex>
#include <sstream>
#include <system_error>

#include "skyreg/sky/observed.h"
#include "skyreg/util/units.h"

namespace skyreg {

namespace {

bool HoldsAstrometryNetIndex(const std::filesystem::path& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return false;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("index-", 0) == 0 && entry.path().extension() == ".fits") return true;
  }
  return false;
}

}  // namespace

const Catalog& LoadDeeperCatalog(const std::filesystem::path& path) {
  // Never freed: its address keys the blind pattern index's per-thread cache
  // (DefaultIndexForThread), so a batch of narrow frames opens each index once per thread.
  static std::mutex mutex;
  static std::map<std::string, Catalog> loaded;
  const std::lock_guard<std::mutex> lock(mutex);
  auto it = loaded.find(path.string());
  if (it == loaded.end()) it = loaded.emplace(path.string(), LoadCatalogCached(path, CatalogFormat::kAuto)).first;
  return it->second;
}

CatalogStarsInField CountCatalogStarsInField(const Catalog& catalog, const SolveHints& hints, int width,
                                             int height) {
  CatalogStarsInField out;
  if (!hints.focal_mm || !hints.pixel_um || !(*hints.focal_mm > 0) || !(*hints.pixel_um > 0) || width < 1 ||
      height < 1 || catalog.empty()) {
    return out;
  }
  const double pixel_over_focal = *hints.pixel_um * 1e-3 / *hints.focal_mm;  // radians per pixel at the axis
  const double a = std::atan(0.5 * width * pixel_over_focal);
  const double b = std::atan(0.5 * height * pixel_over_focal);
  const double r = std::atan(0.5 * std::hypot(width, height) * pixel_over_focal);
  if (2 * r > 60 * kDegToRad) return out;
  out.width_deg = 2 * a / kDegToRad;
  out.height_deg = 2 * b / kDegToRad;
  const double frame_sr = 4.0 * std::asin(std::sin(a) * std::sin(b));
  std::optional<RaDec> centre;
  if (hints.equatorial) {
    centre = RaDec{hints.equatorial->ra_rad, hints.equatorial->dec_rad};
  } else if (hints.mount && hints.site && hints.time) {
    const ObservedFrame frame(*hints.site, *hints.time);
    centre = frame.ObservedToIcrs(hints.mount->az_rad, hints.mount->el_rad);
  }
  if (centre) {
    const double cone_sr = 2.0 * kPi * (1.0 - std::cos(r));
    const size_t in_cone = catalog.Cone(centre->ra_rad, centre->dec_rad, r).size();
    out.stars = static_cast<double>(in_cone) * frame_sr / cone_sr;
    out.at_pointing = true;
  } else {
    out.stars = static_cast<double>(catalog.size()) * frame_sr / (4.0 * kPi);
  }
  out.known = true;
  return out;
}

std::vector<std::filesystem::path> InstalledDeeperCatalogs() {
  std::vector<std::filesystem::path> out;
  if (HoldsAstrometryNetIndex("/usr/share/astrometry")) out.emplace_back("/usr/share/astrometry");
  std::error_code ec;
  if (std::filesystem::is_directory("/usr/share/stellarium/stars/default", ec)) {
    out.emplace_back("/usr/share/stellarium/stars/default");
  }
  return out;
}

const Catalog* ChooseCatalogForField(const Catalog& given, const SolveHints& hints, int width, int height,
                                     const std::vector<std::filesystem::path>& deeper, double min_stars,
                                     CatalogChoice* choice) {
  *choice = CatalogChoice();
  choice->given_path = given.Info().path;
  choice->given = CountCatalogStarsInField(given, hints, width, height);
  if (!choice->given.known || choice->given.stars >= min_stars) return &given;
  for (const std::filesystem::path& path : deeper) {
    const Catalog& candidate = LoadDeeperCatalog(path);
    const CatalogStarsInField count = CountCatalogStarsInField(candidate, hints, width, height);
    if (count.stars > choice->given.stars) {
      choice->deeper_used = true;
      choice->deeper_path = path.string();
      choice->deeper = count;
      return &candidate;
    }
  }
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  os << "the catalogue (" << choice->given_path << ") has about ";
  os.precision(1);
  os << choice->given.stars << " stars in this ";
  os.precision(2);
  os << choice->given.width_deg << " x " << choice->given.height_deg << " deg field (fewer than "
     << static_cast<int>(min_stars) << ")";
  if (deeper.empty()) {
    os << " and no deeper catalogue was tried: `apt-get install astrometry-data-tycho2` "
          "(1.9 million Tycho-2 stars to V ~12, then used by itself for narrow fields), or pass "
          "--deep-catalog FILE or --catalog FILE";
  } else {
    os << " and no deeper catalogue given holds more there";
  }
  choice->shortfall = os.str();
  return &given;
}

nlohmann::json CatalogChoiceToJson(const CatalogChoice& choice) {
  nlohmann::json j = {{"path", choice.deeper_used ? choice.deeper_path : choice.given_path}};
  if (choice.blind_retry) {
    j["deeper_than"] = {{"path", choice.given_path}, {"why", "the blind solve identified nothing with it"}};
    return j;
  }
  if (!choice.given.known) {
    j["stars_in_field"] = nullptr;
    return j;
  }
  const CatalogStarsInField& used = choice.deeper_used ? choice.deeper : choice.given;
  j["stars_in_field"] = used.stars;
  j["counted_at_pointing"] = used.at_pointing;
  j["field_deg"] = {used.width_deg, used.height_deg};
  if (choice.deeper_used) {
    j["deeper_than"] = {{"path", choice.given_path}, {"stars_in_field", choice.given.stars}};
  }
  if (!choice.shortfall.empty()) j["shortfall"] = choice.shortfall;
  return j;
}

}  // namespace skyreg
