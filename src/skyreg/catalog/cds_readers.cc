// Readers for the CDS fixed-format catalogues, by the byte-by-byte descriptions of their ReadMe
// files (bytes below are 1-based and inclusive, as in the ReadMe):
//
// I/239 hip_main.dat (ESA 1997), '|' before every field:
//   9-14 HIP, 18-28 RAhms "hh mm ss.ss", 30-40 DEdms "sdd mm ss.s", 42-46 Vmag,
//   52-63 RAdeg, 65-76 DEdeg (ICRS, epoch J1991.25; blank for the 263 stars without an
//   astrometric solution, whose RAhms/DEdms are used instead), 80-86 Plx mas, 88-95 pmRA
//   (mu_alpha*cos dec) and 97-104 pmDE mas/yr, 246-251 B-V, 275-281 Hpmag, 391-396 HD.
// I/311 hip2.dat (van Leeuwen 2007), blank-separated:
//   1-6 HIP, 16-28 RArad, 30-42 DErad (radians, ICRS, epoch J1991.25), 44-50 Plx mas,
//   52-59 pmRA, 61-68 pmDE mas/yr, 130-136 Hpmag, 153-158 B-V, 166-171 V-I.
// I/259 Tycho-2 catalog.dat (Hog et al. 2000), '|'-separated:
//   1-4 TYC1, 6-10 TYC2, 12 TYC3, 14 pflag [ PX], 16-27 RAmdeg, 29-40 DEmdeg (mean position,
//   ICRS, epoch J2000), 42-48 pmRA, 50-56 pmDE mas/yr, 111-116 BTmag, 124-129 VTmag,
//   143-148 HIP, 153-164 RAdeg, 166-177 DEdeg (observed Tycho-2 position at epoch
//   1990 + 179-182 / 184-187).
// Negative Hipparcos parallaxes (allowed by the catalogue) are kept out of parallax_mas: it is
// set to 0 with has_parallax = false, since a negative parallax cannot move a star.
#include <cmath>
#include <string>

#include "skyreg/catalog/readers.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

// One line with the ReadMe's 1-based inclusive byte ranges.
class FixedLine {
 public:
  FixedLine(std::string_view line, std::string where) : line_(line), where_(std::move(where)) {}
  const std::string& where() const { return where_; }
  std::string_view Field(size_t first, size_t last) const {
    if (first > line_.size()) return {};
    return line_.substr(first - 1, std::min(last, line_.size()) - first + 1);
  }
  bool Blank(size_t first, size_t last) const { return IsBlank(Field(first, last)); }
  double Number(size_t first, size_t last, const char* label) const {
    return ParseDouble(Field(first, last), where_ + " " + label);
  }
  // NaN when blank.
  double OptionalNumber(size_t first, size_t last, const char* label) const {
    return Blank(first, last) ? std::nan("") : Number(first, last, label);
  }
  long long Integer(size_t first, size_t last, const char* label) const {
    return ParseInt(Field(first, last), where_ + " " + label);
  }
  void RequireLength(size_t min_length, const char* format) const {
    SKYREG_REQUIRE(line_.size() >= min_length, where_ << ": " << format << " record must have "
                                                      << "at least " << min_length
                                                      << " bytes, got " << line_.size());
  }

 private:
  std::string_view line_;
  std::string where_;
};

void RequireRaDec(const FixedLine& f, double ra_deg, double dec_deg) {
  SKYREG_REQUIRE(ra_deg >= 0 && ra_deg <= 360 && std::abs(dec_deg) <= 90,
                 f.where() << ": position out of range: RA " << ra_deg << " deg, Dec " << dec_deg
                           << " deg");
}

void SetParallax(Star& star, double plx_mas) {
  star.has_parallax = std::isfinite(plx_mas) && plx_mas > 0;
  star.parallax_mas = star.has_parallax ? plx_mas : 0.0;
}

// "hh mm ss.ss" / "sdd mm ss.s" of hip_main RAhms/DEdms, in degrees.
double ParseSpacedSexagesimal(std::string_view text, bool hours, const std::string& what) {
  std::string_view t = Trim(text);
  int sign = 1;
  if (!t.empty() && (t[0] == '-' || t[0] == '+')) {
    sign = t[0] == '-' ? -1 : 1;
    t.remove_prefix(1);
  }
  std::vector<std::string> parts = Split(t, ' ');
  SKYREG_REQUIRE(parts.size() == 3, what << ": expected '" << (hours ? "hh mm ss.ss" : "sdd mm ss.s")
                                         << "', got '" << text << "'");
  const double a = ParseDouble(parts[0], what), m = ParseDouble(parts[1], what),
               s = ParseDouble(parts[2], what);
  SKYREG_REQUIRE(m < 60 && s <= 60, what << ": minutes/seconds out of range in '" << text << "'");
  return sign * (a + m / 60 + s / 3600) * (hours ? 15.0 : 1.0);
}

template <typename ParseLine>
std::vector<Star> ReadLines(const std::filesystem::path& path, ParseLine parse) {
  const std::string text = ReadFileToString(path);
  std::vector<Star> stars;
  size_t line_number = 0;
  for (std::string_view line : catalog_internal::SplitLines(text)) {
    ++line_number;
    if (IsBlank(line)) continue;
    stars.push_back(parse(FixedLine(line, catalog_internal::WhereLine(path, line_number))));
  }
  SKYREG_REQUIRE(!stars.empty(), path.string() << ": no star records found");
  return stars;
}

Star ParseHipMain(const FixedLine& f) {
  f.RequireLength(281, "hip_main.dat");
  SKYREG_REQUIRE(f.Field(1, 2) == "H|", f.where() << ": hip_main.dat record must start with "
                                                     "'H|', got '" << f.Field(1, 2) << "'");
  Star star;
  star.source = "hip1";
  star.id = "HIP " + std::to_string(f.Integer(9, 14, "HIP"));
  star.epoch_jyear = 1991.25;
  double ra_deg, dec_deg;
  if (!f.Blank(52, 63) || !f.Blank(65, 76)) {
    ra_deg = f.Number(52, 63, "RAdeg");
    dec_deg = f.Number(65, 76, "DEdeg");
  } else {
    ra_deg = ParseSpacedSexagesimal(f.Field(18, 28), true, f.where() + " RAhms");
    dec_deg = ParseSpacedSexagesimal(f.Field(30, 40), false, f.where() + " DEdms");
  }
  RequireRaDec(f, ra_deg, dec_deg);
  star.ra_rad = ra_deg * kDegToRad;
  star.dec_rad = dec_deg * kDegToRad;
  SetParallax(star, f.OptionalNumber(80, 86, "Plx"));
  const double pmra = f.OptionalNumber(88, 95, "pmRA"), pmde = f.OptionalNumber(97, 104, "pmDE");
  star.has_proper_motion = std::isfinite(pmra) && std::isfinite(pmde);
  if (star.has_proper_motion) {
    star.pmra_masyr = pmra;
    star.pmdec_masyr = pmde;
  }
  const double hp = f.OptionalNumber(275, 281, "Hpmag"), v = f.OptionalNumber(42, 46, "Vmag");
  SKYREG_REQUIRE(std::isfinite(hp) || std::isfinite(v),
                 f.where() << ": neither Hpmag (bytes 275-281) nor Vmag (42-46) is given");
  star.mag = std::isfinite(hp) ? hp : v;
  star.color_bv = f.OptionalNumber(246, 251, "B-V");
  return star;
}

Star ParseHip2(const FixedLine& f) {
  f.RequireLength(171, "hip2.dat");
  Star star;
  star.source = "hip2";
  star.id = "HIP " + std::to_string(f.Integer(1, 6, "HIP"));
  star.epoch_jyear = 1991.25;
  const double ra_rad = f.Number(16, 28, "RArad"), dec_rad = f.Number(30, 42, "DErad");
  RequireRaDec(f, ra_rad * kRadToDeg, dec_rad * kRadToDeg);
  star.ra_rad = ra_rad;
  star.dec_rad = dec_rad;
  SetParallax(star, f.Number(44, 50, "Plx"));
  star.pmra_masyr = f.Number(52, 59, "pmRA");
  star.pmdec_masyr = f.Number(61, 68, "pmDE");
  star.has_proper_motion = true;
  star.mag = f.Number(130, 136, "Hpmag");
  star.color_bv = f.OptionalNumber(153, 158, "B-V");
  return star;
}

Star ParseTycho2(const FixedLine& f) {
  f.RequireLength(187, "Tycho-2 catalog.dat");
  Star star;
  star.source = "tycho2";
  star.id = "TYC " + std::to_string(f.Integer(1, 4, "TYC1")) + "-" +
            std::to_string(f.Integer(6, 10, "TYC2")) + "-" +
            std::to_string(f.Integer(12, 12, "TYC3"));
  const std::string_view pflag = f.Field(14, 14);
  SKYREG_REQUIRE(pflag == " " || pflag == "P" || pflag == "X",
                 f.where() << " pflag: expected ' ', 'P' or 'X', got '" << pflag << "'");
  double ra_deg, dec_deg;
  if (pflag != "X") {
    ra_deg = f.Number(16, 27, "RAmdeg");
    dec_deg = f.Number(29, 40, "DEmdeg");
    star.epoch_jyear = 2000.0;
    star.pmra_masyr = f.Number(42, 48, "pmRA");
    star.pmdec_masyr = f.Number(50, 56, "pmDE");
    star.has_proper_motion = true;
  } else {
    // No mean position: the observed Tycho-2 position at its own epoch, without motion.
    ra_deg = f.Number(153, 164, "RAdeg");
    dec_deg = f.Number(166, 177, "DEdeg");
    star.epoch_jyear =
        1990.0 + 0.5 * (f.Number(179, 182, "EpRA-1990") + f.Number(184, 187, "EpDE-1990"));
  }
  RequireRaDec(f, ra_deg, dec_deg);
  star.ra_rad = ra_deg * kDegToRad;
  star.dec_rad = dec_deg * kDegToRad;
  const double bt = f.OptionalNumber(111, 116, "BTmag"), vt = f.OptionalNumber(124, 129, "VTmag");
  if (std::isfinite(bt) && std::isfinite(vt)) {
    star.mag = vt - 0.090 * (bt - vt);  // Johnson V, ReadMe note 7
    star.color_bv = 0.850 * (bt - vt);
  } else if (std::isfinite(vt)) {
    star.mag = vt;
  } else {
    SKYREG_REQUIRE(std::isfinite(bt),
                   f.where() << ": neither BTmag (bytes 111-116) nor VTmag (124-129) is given");
    star.mag = bt;
  }
  return star;
}

}  // namespace

std::vector<Star> ReadHipparcosMain(const std::filesystem::path& path) {
  return ReadLines(path, ParseHipMain);
}

std::vector<Star> ReadHipparcos2(const std::filesystem::path& path) {
  return ReadLines(path, ParseHip2);
}

std::vector<Star> ReadTycho2(const std::filesystem::path& path) {
  return ReadLines(path, ParseTycho2);
}

}  // namespace skyreg
