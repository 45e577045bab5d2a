// CSV star lists with a header row (see catalog.h for the column names and epochs). Fields may
// be double-quoted ("a,b" keeps its comma; "" is a quote). Lines starting with '#' and blank
// lines are skipped (Gaia archive exports may carry '#' metadata lines).
#include <cmath>
#include <map>
#include <optional>
#include <string>

#include "skyreg/catalog/readers.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

enum class Column { kRa, kDec, kMag, kPmra, kPmdec, kParallax, kId, kName, kBv, kEpoch };

// Accepted header names (lower case) for each column.
const std::map<std::string, Column>& ColumnNames() {
  static const std::map<std::string, Column> names = {
      {"ra", Column::kRa},           {"ra_deg", Column::kRa},
      {"dec", Column::kDec},         {"dec_deg", Column::kDec},
      {"mag", Column::kMag},         {"phot_g_mean_mag", Column::kMag},
      {"pmra", Column::kPmra},       {"pmra_masyr", Column::kPmra},
      {"pmdec", Column::kPmdec},     {"pmdec_masyr", Column::kPmdec},
      {"parallax", Column::kParallax}, {"parallax_mas", Column::kParallax},
      {"id", Column::kId},           {"source_id", Column::kId},
      {"name", Column::kName},       {"bv", Column::kBv},
      {"color_bv", Column::kBv},     {"epoch", Column::kEpoch},
      {"ref_epoch", Column::kEpoch}, {"epoch_jyear", Column::kEpoch},
  };
  return names;
}

// Splits one CSV line honouring double quotes; throws on an unterminated quote.
std::vector<std::string> SplitCsv(std::string_view line, const std::string& where) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        fields.back().push_back('"');
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        fields.back().push_back(c);
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      fields.emplace_back();
    } else {
      fields.back().push_back(c);
    }
  }
  SKYREG_REQUIRE(!quoted, where << ": unterminated double quote");
  return fields;
}

std::string Lower(std::string_view text) {
  std::string out(Trim(text));
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

}  // namespace

std::vector<Star> ReadStarCsv(const std::filesystem::path& path, double default_epoch_jyear) {
  const std::string text = ReadFileToString(path);
  std::map<Column, size_t> column_index;
  std::vector<std::string> header;
  bool gaia_names = false;
  std::vector<Star> stars;
  size_t line_number = 0;
  for (std::string_view line : catalog_internal::SplitLines(text)) {
    ++line_number;
    if (IsBlank(line) || Trim(line)[0] == '#') continue;
    const std::string where = catalog_internal::WhereLine(path, line_number);
    std::vector<std::string> fields = SplitCsv(line, where);
    if (header.empty()) {
      header = fields;
      for (size_t i = 0; i < fields.size(); ++i) {
        const std::string name = Lower(fields[i]);
        gaia_names |= name == "source_id" || name == "phot_g_mean_mag" || name == "ref_epoch";
        auto it = ColumnNames().find(name);
        if (it == ColumnNames().end()) continue;  // other columns are ignored
        SKYREG_REQUIRE(!column_index.count(it->second),
                       where << ": header names column '" << name << "' twice (or an alias)");
        column_index[it->second] = i;
      }
      for (auto [column, label] : {std::pair{Column::kRa, "ra"}, std::pair{Column::kDec, "dec"},
                                   std::pair{Column::kMag, "mag (or phot_g_mean_mag)"}}) {
        SKYREG_REQUIRE(column_index.count(column),
                       where << ": CSV header has no '" << label << "' column");
      }
      if (default_epoch_jyear <= 0) default_epoch_jyear = gaia_names ? 2016.0 : 2000.0;
      continue;
    }
    SKYREG_REQUIRE(fields.size() == header.size(),
                   where << ": expected " << header.size() << " comma-separated fields (as in "
                         << "the header), got " << fields.size());
    auto field = [&](Column c) -> std::optional<std::string_view> {
      auto it = column_index.find(c);
      if (it == column_index.end() || IsBlank(fields[it->second])) return std::nullopt;
      return Trim(fields[it->second]);
    };
    auto number = [&](Column c, const char* label) -> std::optional<double> {
      auto f = field(c);
      if (!f) return std::nullopt;
      return ParseDouble(*f, where + " " + label);
    };
    auto required = [&](Column c, const char* label) {
      std::optional<double> v = number(c, label);
      SKYREG_REQUIRE(v.has_value(), where << " " << label << ": required value is empty");
      return *v;
    };
    Star star;
    star.source = gaia_names ? "gaia" : "csv";
    const double ra_deg = required(Column::kRa, "ra");
    const double dec_deg = required(Column::kDec, "dec");
    SKYREG_REQUIRE(ra_deg >= -360 && ra_deg <= 360 && std::abs(dec_deg) <= 90,
                   where << ": position out of range: ra " << ra_deg << " deg, dec " << dec_deg
                         << " deg (expected degrees)");
    star.ra_rad = WrapTwoPi(ra_deg * kDegToRad);
    star.dec_rad = dec_deg * kDegToRad;
    star.mag = required(Column::kMag, "mag");
    const std::optional<double> pmra = number(Column::kPmra, "pmra");
    const std::optional<double> pmdec = number(Column::kPmdec, "pmdec");
    star.has_proper_motion = pmra.has_value() && pmdec.has_value();
    if (star.has_proper_motion) {
      star.pmra_masyr = *pmra;
      star.pmdec_masyr = *pmdec;
    }
    const std::optional<double> plx = number(Column::kParallax, "parallax");
    star.has_parallax = plx.has_value() && *plx > 0;
    star.parallax_mas = star.has_parallax ? *plx : 0.0;
    if (auto bv = number(Column::kBv, "bv")) star.color_bv = *bv;
    star.epoch_jyear = number(Column::kEpoch, "epoch").value_or(default_epoch_jyear);
    const size_t row = stars.size() + 1;
    if (auto id = field(Column::kId)) {
      star.id = gaia_names ? "Gaia " + std::string(*id) : std::string(*id);
    } else {
      star.id = "CSV " + std::to_string(row);
    }
    if (auto name = field(Column::kName)) star.name = std::string(*name);
    stars.push_back(std::move(star));
  }
  SKYREG_REQUIRE(!header.empty(), path.string() << ": empty CSV file (no header row)");
  SKYREG_REQUIRE(!stars.empty(), path.string() << ": CSV has a header but no star rows");
  return stars;
}

}  // namespace skyreg
