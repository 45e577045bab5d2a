#include "skyreg/catalog/deep_sky.h"

#include <sqlite3.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "skyreg/util/error.h"
#include "skyreg/util/strings.h"

namespace skyreg {

std::filesystem::path DefaultDeepSkyCatalogPath() { return "/usr/share/kstars/OpenNGC.kscat"; }

namespace {

struct DbCloser {
  void operator()(sqlite3* db) const { sqlite3_close_v2(db); }
};
struct StatementFinalizer {
  void operator()(sqlite3_stmt* s) const { sqlite3_finalize(s); }
};

std::string Text(sqlite3_stmt* s, int column) {
  const unsigned char* t = sqlite3_column_text(s, column);
  return t == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(t));
}

double RealOrNan(sqlite3_stmt* s, int column) {
  return sqlite3_column_type(s, column) == SQLITE_NULL ? std::nan("") : sqlite3_column_double(s, column);
}

// "NGC1976" -> "NGC 1976", "IC0434" -> "IC 434"; "" for other identifiers.
std::string NgcIcName(const std::string& id) {
  for (const char* prefix : {"NGC", "IC"}) {
    const size_t n = std::char_traits<char>::length(prefix);
    if (id.size() > n && id.compare(0, n, prefix) == 0) {
      size_t i = n;
      while (i + 1 < id.size() && id[i] == '0') ++i;
      return std::string(prefix) + " " + id.substr(i);
    }
  }
  return "";
}

}  // namespace

std::vector<DeepSkyObject> LoadDeepSkyCatalog(const std::filesystem::path& path) {
  SKYREG_REQUIRE(std::filesystem::is_regular_file(path), path.string() << ": no such deep-sky catalogue");
  sqlite3* raw = nullptr;
  const std::string uri = path.string();
  const int rc = sqlite3_open_v2(uri.c_str(), &raw, SQLITE_OPEN_READONLY, nullptr);
  std::unique_ptr<sqlite3, DbCloser> db(raw);
  SKYREG_REQUIRE(rc == SQLITE_OK, path.string() << ": cannot open as an SQLite database: "
                                                << (raw ? sqlite3_errmsg(raw) : "out of memory"));
  sqlite3_stmt* raw_statement = nullptr;
  const char* query =
      "SELECT type, ra, dec, magnitude, name, long_name, catalog_identifier, major_axis, minor_axis FROM cat";
  SKYREG_REQUIRE(sqlite3_prepare_v2(db.get(), query, -1, &raw_statement, nullptr) == SQLITE_OK,
                 path.string() << ": not a KStars deep-sky catalogue (table cat with type, ra, dec, magnitude, "
                                  "name, long_name, catalog_identifier, major_axis, minor_axis): "
                               << sqlite3_errmsg(db.get()));
  std::unique_ptr<sqlite3_stmt, StatementFinalizer> statement(raw_statement);
  std::vector<DeepSkyObject> out;
  int step;
  while ((step = sqlite3_step(statement.get())) == SQLITE_ROW) {
    sqlite3_stmt* s = statement.get();
    DeepSkyObject o;
    o.type = sqlite3_column_int(s, 0);
    if (o.type == 0 || o.type == 1 || o.type == 17 || o.type == 255) continue;
    o.ra_deg = sqlite3_column_double(s, 1);
    o.dec_deg = sqlite3_column_double(s, 2);
    if (!std::isfinite(o.ra_deg) || !std::isfinite(o.dec_deg) || o.dec_deg < -90 || o.dec_deg > 90) continue;
    o.mag = RealOrNan(s, 3);
    o.name = std::string(Trim(Text(s, 4)));
    if (o.name.empty()) continue;
    const std::string id(Trim(Text(s, 6)));
    o.major_arcmin = RealOrNan(s, 7);
    o.minor_arcmin = RealOrNan(s, 8);
    o.catalog = id.rfind("NGC", 0) == 0 ? "ngc" : id.rfind("IC", 0) == 0 ? "ic" : "other";
    auto add = [&](const std::string& n) {
      if (!n.empty() && std::find(o.names.begin(), o.names.end(), n) == o.names.end()) o.names.push_back(n);
    };
    add(o.name);
    add(NgcIcName(id));
    for (const std::string& part : Split(Text(s, 5), ',')) add(std::string(Trim(part)));
    out.push_back(std::move(o));
  }
  SKYREG_REQUIRE(step == SQLITE_DONE, path.string() << ": reading the deep-sky catalogue failed: "
                                                    << sqlite3_errmsg(db.get()));
  std::stable_sort(out.begin(), out.end(), [](const DeepSkyObject& a, const DeepSkyObject& b) {
    const bool ka = std::isfinite(a.mag), kb = std::isfinite(b.mag);
    if (ka != kb) return ka;
    return ka && a.mag < b.mag;
  });
  return out;
}

std::vector<DeepSkyObject> LoadDefaultDeepSkyCatalog() {
  const std::filesystem::path path = DefaultDeepSkyCatalogPath();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return {};
  return LoadDeepSkyCatalog(path);
}

}  // namespace skyreg
