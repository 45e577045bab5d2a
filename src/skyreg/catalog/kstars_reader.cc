// Readers for the two KStars star files shipped in Debian kstars-data.
//
// stars.dat (text), columns 0-based as documented by the file's own header line
// "RA DEC pmRA pmDEC plx mag BV SpT b? dV vper, genetive name, long name":
//   [0,9) RA hhmmss.ss   [10,19) Dec sddmmss.s   [20,29) pmRA mas/yr   [29,38) pmDec mas/yr
//   [38,45) parallax mas [45,51) V mag          [51,56) B-V           [56,58) spectral type
//   [59] multiplicity flag, then optionally " dV period" and ", bayer, long name".
// The epoch J2000.0 was established by comparing with Hipparcos: Vega's RA in the file
// (18 36 56.34) is the J1991.25 Hipparcos value (18 36 56.19) moved by its proper motion
// over 8.75 yr, and likewise Sirius.
//
// Binary star data (KStars data/README.binfileformat, checked against the files): a 124-byte
// text preamble, a 2-byte endianness tag (bytes 'S','K' = little-endian writer), a 1-byte
// format version, a uint16 field count, 16-byte field descriptors (char name[10], int8 size,
// uint8 type, int32 scale), a uint32 index size and 12-byte index entries (uint32 trixel,
// uint32 byte offset, uint32 record count) for the HTM trixels, then 5 bytes of expansion
// fields (int16 faint mag*100, uint8 HTM level, uint16 max stars per trixel) and the records.
// Star records scale RA to hours*1e6, Dec to deg*1e5, pm and parallax *10, mag and B-V *100
// as the descriptors say; HD is stored unscaled (KStars reads it raw although the table says 10).
// The binary positions are not all at one epoch: Sirius' record (101.288535, -16.713140 deg) is
// the I/239 J1991.25 position, 11.7" from its J2000 place, but most records with a proper motion
// are at J2000.0 as stars.dat is (AssignHdNumbers below); the reader labels them J1991.25.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <string>

#include "skyreg/catalog/readers.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

std::string CollapseSpaces(std::string_view text) {
  std::string out;
  for (char c : Trim(text)) {
    if (c == ' ' && !out.empty() && out.back() == ' ') continue;
    out.push_back(c);
  }
  return out;
}

// Parses a fixed sexagesimal field "hhmmss.ss" / "ddmmss.s" (no sign) into units of the first
// component; checks minutes and seconds < 60 and that the first 4 characters are digits.
double ParseSexagesimal(std::string_view text, std::string_view what) {
  SKYREG_REQUIRE(text.size() >= 5, what << ": expected ddmmss[.s], got '" << text << "'");
  for (int i = 0; i < 4; ++i) {
    SKYREG_REQUIRE(text[i] >= '0' && text[i] <= '9',
                   what << ": expected ddmmss[.s], got '" << text << "'");
  }
  double a = (text[0] - '0') * 10 + (text[1] - '0');
  double m = (text[2] - '0') * 10 + (text[3] - '0');
  double s = ParseDouble(text.substr(4), what);
  // Seconds of exactly 60 occur in stars.dat (e.g. "003260.00", a rounding carry that was not
  // propagated); the value is still right, so they are accepted.
  SKYREG_REQUIRE(m < 60 && s >= 0 && s <= 60, what << ": minutes/seconds out of range in '"
                                                   << text << "'");
  return a + m / 60.0 + s / 3600.0;
}

Star ParseKStarsTextLine(std::string_view line, const std::string& where, size_t record) {
  SKYREG_REQUIRE(line.size() >= 60, where << ": KStars stars.dat record must have at least 60 "
                                          "columns, got " << line.size());
  Star star;
  star.source = "kstars";
  // Fallback id from the record's own J2000 position text (the file has no numbers); replaced
  // by "HD <n>" when the binary files beside stars.dat identify the star (AssignHdNumbers).
  star.id = "KS J" + std::string(line.substr(0, 9)) + std::string(line.substr(10, 9));
  (void)record;
  double ra_h = ParseSexagesimal(line.substr(0, 9), where + " RA");
  SKYREG_REQUIRE(ra_h < 24, where << " RA: hours must be < 24, got '" << line.substr(0, 9) << "'");
  char sign = line[10];
  SKYREG_REQUIRE(sign == '+' || sign == '-', where << " Dec: expected a sign (+/-) in column 11, "
                                                   "got '" << line.substr(10, 9) << "'");
  double dec_deg = ParseSexagesimal(line.substr(11, 8), where + " Dec");
  SKYREG_REQUIRE(dec_deg <= 90, where << " Dec: |dec| must be <= 90, got '"
                                      << line.substr(10, 9) << "'");
  star.ra_rad = ra_h * 15.0 * kDegToRad;
  star.dec_rad = (sign == '-' ? -dec_deg : dec_deg) * kDegToRad;
  star.epoch_jyear = 2000.0;
  star.pmra_masyr = ParseDouble(line.substr(20, 9), where + " pmRA");
  star.pmdec_masyr = ParseDouble(line.substr(29, 9), where + " pmDec");
  star.has_proper_motion = true;
  star.parallax_mas = ParseDouble(line.substr(38, 7), where + " parallax");
  star.has_parallax = star.parallax_mas > 0;
  if (!star.has_parallax) star.parallax_mas = 0;
  star.mag = ParseDouble(line.substr(45, 6), where + " mag");
  if (!IsBlank(line.substr(51, 5))) star.color_bv = ParseDouble(line.substr(51, 5), where + " B-V");
  if (line.size() > 60) {
    std::string_view rest = line.substr(60);
    size_t comma = rest.find(',');
    if (comma != std::string_view::npos) {
      std::string_view names = rest.substr(comma + 1);
      size_t comma2 = names.find(',');
      std::string bayer = CollapseSpaces(names.substr(0, comma2));
      std::string proper =
          comma2 == std::string_view::npos ? std::string() : CollapseSpaces(names.substr(comma2 + 1));
      star.name = !proper.empty() ? proper : bayer;
    }
  }
  return star;
}

// Little/big-endian integer reads from a byte buffer with bounds already checked by the caller.
struct ByteReader {
  const unsigned char* data;
  size_t size;
  bool big_endian = false;
  uint64_t Unsigned(size_t offset, int bytes) const {
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) {
      int k = big_endian ? i : bytes - 1 - i;
      v = (v << 8) | data[offset + k];
    }
    return v;
  }
  int64_t Signed(size_t offset, int bytes) const {
    uint64_t v = Unsigned(offset, bytes);
    uint64_t sign_bit = uint64_t{1} << (8 * bytes - 1);
    return (v & sign_bit) ? static_cast<int64_t>(v) - static_cast<int64_t>(sign_bit << 1)
                          : static_cast<int64_t>(v);
  }
};

struct BinField {
  size_t offset = 0;  // within the record
  int size = 0;
  int type = 0;
  int32_t scale = 0;
};

struct BinFile {
  std::string bytes;
  ByteReader reader{nullptr, 0, false};
  std::map<std::string, BinField> fields;
  size_t record_size = 0;
  size_t data_begin = 0;
  size_t record_count = 0;
};

// Parses preamble, field table and index of a KStars binary file and checks that the index
// describes one contiguous run of records that ends at the end of the file.
BinFile ParseBinHeader(const std::filesystem::path& path, bool star_expansion_fields) {
  BinFile f;
  f.bytes = ReadFileToString(path);
  const std::string where = path.string();
  const size_t n = f.bytes.size();
  SKYREG_REQUIRE(n >= 129, where << ": too short for a KStars binary file (" << n << " bytes)");
  const auto* u = reinterpret_cast<const unsigned char*>(f.bytes.data());
  bool big_endian = false;
  if (u[124] == 'S' && u[125] == 'K') {
    big_endian = false;
  } else if (u[124] == 'K' && u[125] == 'S') {
    big_endian = true;
  } else {
    SKYREG_REQUIRE(false, where << ": byte 124: expected the KStars endianness tag 'KS'/'SK'");
  }
  f.reader = ByteReader{u, n, big_endian};
  size_t pos = 127;  // byte 126 is the format version
  const size_t field_count = f.reader.Unsigned(pos, 2);
  pos += 2;
  SKYREG_REQUIRE(field_count >= 1 && field_count <= 64 && pos + 16 * field_count + 4 <= n,
                 where << ": byte 127: implausible field count " << field_count);
  size_t offset = 0;
  for (size_t i = 0; i < field_count; ++i, pos += 16) {
    std::string name(reinterpret_cast<const char*>(u + pos), 10);
    name = name.substr(0, name.find('\0'));
    BinField field;
    field.offset = offset;
    field.size = static_cast<int8_t>(u[pos + 10]);
    field.type = u[pos + 11];
    field.scale = static_cast<int32_t>(f.reader.Signed(pos + 12, 4));
    SKYREG_REQUIRE(field.size > 0, where << ": byte " << pos << ": field '" << name
                                         << "' has size " << field.size);
    offset += field.size;
    f.fields[name] = field;
  }
  f.record_size = offset;
  const size_t index_count = f.reader.Unsigned(pos, 4);
  pos += 4;
  SKYREG_REQUIRE(index_count >= 1 && pos + 12 * index_count <= n,
                 where << ": byte " << pos - 4 << ": implausible index size " << index_count);
  size_t expected = 0;
  for (size_t i = 0; i < index_count; ++i, pos += 12) {
    size_t rec_offset = f.reader.Unsigned(pos + 4, 4);
    size_t rec_count = f.reader.Unsigned(pos + 8, 4);
    if (i == 0) {
      f.data_begin = expected = rec_offset;
    }
    SKYREG_REQUIRE(rec_offset == expected,
                   where << ": byte " << pos << ": index entry " << i << " points to offset "
                         << rec_offset << ", expected " << expected << " (records not contiguous)");
    expected += rec_count * f.record_size;
    f.record_count += rec_count;
  }
  const size_t header_end = pos + (star_expansion_fields ? 5 : 0);
  SKYREG_REQUIRE(f.data_begin >= header_end,
                 where << ": data offset " << f.data_begin << " overlaps the header");
  SKYREG_REQUIRE(expected == n, where << ": index describes " << f.record_count
                                      << " records ending at byte " << expected
                                      << " but the file has " << n << " bytes");
  return f;
}

const BinField& RequireField(const BinFile& f, const std::filesystem::path& path,
                             const std::string& name, int min_size) {
  auto it = f.fields.find(name);
  SKYREG_REQUIRE(it != f.fields.end() && it->second.size >= min_size,
                 path.string() << ": field table has no field '" << name << "' of " << min_size
                               << "+ bytes");
  return it->second;
}

double ScaledValue(const BinFile& f, size_t record_offset, const BinField& field) {
  double raw = static_cast<double>(f.reader.Signed(record_offset + field.offset, field.size));
  return field.scale > 0 ? raw / field.scale : raw;
}

std::string FixedString(const BinFile& f, size_t record_offset, const BinField& field) {
  const char* p = f.bytes.data() + record_offset + field.offset;
  size_t len = strnlen(p, field.size);
  return CollapseSpaces(std::string_view(p, len));
}

}  // namespace

namespace catalog_internal {

std::vector<std::string_view> SplitLines(std::string_view text) {
  std::vector<std::string_view> lines;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    lines.push_back(line);
    start = end + 1;
  }
  return lines;
}

std::string WhereLine(const std::filesystem::path& path, size_t line_number) {
  return path.string() + ":" + std::to_string(line_number);
}

}  // namespace catalog_internal

namespace {

// Gives the stars of stars.dat the HD numbers of namedstars.dat/unnamedstars.dat (the same
// Hipparcos stars, with HD numbers): each binary star is matched to the nearest stars.dat star
// within kMatchArcsec and kMatchMag, at its own place or at that place carried from J1991.25 to
// J2000.0 by its proper motion, whichever is nearer: the binary files are not at one epoch.
// Sirius' record is at J1991.25 (above), but Asellus Australis' (HD 74442, 228 mas/yr) is its
// published J2000.0 place (08 44 41.099 +18 09 15.51, Gaia DR3 carried to J2000) to 0.02", as
// stars.dat's is, and 61 Cyg B's (no HD) its J2000.0 place (21 06 55.2648 +38 44 31.400,
// Hipparcos) to 0.15", where J1991.25 would be about 45" off; of the binary stars whose two places differ by more than 0.5",
// 8,661 meet stars.dat at their own place and 400 carried (measured 2026-12-25 with `skyreg
// catalog cone --json` of both files). The J2000-only match of before lost 257 of KStars' 659
// constellation segments. A binary star gives its number to one stars.dat star only (the
// nearest). Measured on Debian's kstars-data: 37,838 of 125,982 stars get an HD number (34,357 by
// the J2000 place alone; the binary files hold 42,864 stars to V 8, some with HD 0, alpha Cen A
// and B among them); the rest keep "KS J...".
void AssignHdNumbers(const std::filesystem::path& stars_dat, std::vector<Star>* stars) {
  // 1": stars.dat rounds to 0.01 s / 0.1" and both come from the same Hipparcos positions; a
  // wrong match needs two Hipparcos stars within 1" and 0.5 mag, which the binary files do not
  // hold (their components share one HD number anyway).
  constexpr double kMatchArcsec = 1.0, kMatchMag = 0.5;
  // Each binary star twice: carried to J2000.0 and at its own place (`owner` its index).
  struct Place {
    double ra_rad, dec_rad, mag;
    size_t owner;
  };
  std::vector<Star> binary;
  std::vector<Place> places;
  for (const char* name : {"namedstars.dat", "unnamedstars.dat"}) {
    const std::filesystem::path file = stars_dat.parent_path() / name;
    if (!std::filesystem::exists(file)) continue;
    for (Star& b : ReadKStarsBinary(file)) {
      if (b.id.rfind("HD ", 0) != 0) continue;
      const size_t k = binary.size();
      places.push_back({b.ra_rad, b.dec_rad, b.mag, k});
      const double dt = 2000.0 - b.epoch_jyear;
      const double dec = b.dec_rad + dt * b.pmdec_masyr * kMasToRad;
      const double ra = b.ra_rad + dt * b.pmra_masyr * kMasToRad / std::max(std::cos(dec), 1e-9);
      places.push_back({ra, dec, b.mag, k});
      binary.push_back(std::move(b));
    }
  }
  if (binary.empty()) return;
  std::sort(places.begin(), places.end(), [](const Place& a, const Place& b) { return a.dec_rad < b.dec_rad; });
  const double radius = kMatchArcsec * kArcsecToRad;
  // For each binary star, the stars.dat star that matched it best (index, distance).
  std::vector<std::pair<size_t, double>> best(binary.size(), {SIZE_MAX, 1e9});
  for (size_t i = 0; i < stars->size(); ++i) {
    const Star& s = (*stars)[i];
    auto lo = std::lower_bound(places.begin(), places.end(), s.dec_rad - radius,
                               [](const Place& p, double d) { return p.dec_rad < d; });
    size_t match = SIZE_MAX;
    double match_d = radius;
    for (auto it = lo; it != places.end() && it->dec_rad <= s.dec_rad + radius; ++it) {
      if (std::abs(it->mag - s.mag) > kMatchMag) continue;
      const double c = std::sin(s.dec_rad) * std::sin(it->dec_rad) +
                       std::cos(s.dec_rad) * std::cos(it->dec_rad) * std::cos(s.ra_rad - it->ra_rad);
      const double d = std::acos(std::clamp(c, -1.0, 1.0));
      if (d <= match_d) {
        match_d = d;
        match = it->owner;
      }
    }
    if (match != SIZE_MAX && match_d < best[match].second) best[match] = {i, match_d};
  }
  for (size_t k = 0; k < binary.size(); ++k) {
    if (best[k].first != SIZE_MAX) (*stars)[best[k].first].id = binary[k].id;
  }
}

}  // namespace

std::vector<Star> ReadKStarsText(const std::filesystem::path& path) {
  const std::string text = ReadFileToString(path);
  std::vector<Star> stars;
  stars.reserve(text.size() / 70);
  size_t line_number = 0;
  for (std::string_view line : catalog_internal::SplitLines(text)) {
    ++line_number;
    if (line.empty() || line[0] == '#' || IsBlank(line)) continue;
    stars.push_back(ParseKStarsTextLine(line, catalog_internal::WhereLine(path, line_number),
                                        stars.size() + 1));
  }
  SKYREG_REQUIRE(!stars.empty(), path.string() << ": no star records found");
  AssignHdNumbers(path, &stars);
  // stars.dat repeats 106 positions (components given twice): the second and later records of
  // a repeated id get " #2", " #3"... in file order, so that ids stay unique and stable.
  std::map<std::string, int> seen;
  for (Star& s : stars) {
    const int n = ++seen[s.id];
    if (n > 1) s.id += " #" + std::to_string(n);
  }
  return stars;
}

std::vector<Star> ReadKStarsBinary(const std::filesystem::path& path) {
  const BinFile f = ParseBinHeader(path, /*star_expansion_fields=*/true);
  const BinField& ra = RequireField(f, path, "RA", 4);
  const BinField& dec = RequireField(f, path, "Dec", 4);
  const BinField& dra = RequireField(f, path, "dRA", 2);
  const BinField& ddec = RequireField(f, path, "dDec", 2);
  const BinField& plx = RequireField(f, path, "parallax", 2);
  const BinField& mag = RequireField(f, path, "mag", 2);
  const BinField* hd = f.fields.count("HD") ? &f.fields.at("HD") : nullptr;
  const BinField* bv = f.fields.count("bv_index") ? &f.fields.at("bv_index") : nullptr;

  // Names: starnames.dat beside namedstars.dat, one record per star record.
  std::vector<std::string> names;
  const std::filesystem::path names_path = path.parent_path() / "starnames.dat";
  if (path.filename() == "namedstars.dat" && std::filesystem::exists(names_path)) {
    const BinFile nf = ParseBinHeader(names_path, /*star_expansion_fields=*/false);
    const BinField& bayer = RequireField(nf, names_path, "bayerName", 1);
    const BinField& longname = RequireField(nf, names_path, "longName", 1);
    SKYREG_REQUIRE(nf.record_count == f.record_count,
                   names_path.string() << ": has " << nf.record_count << " names for "
                                       << f.record_count << " stars in " << path.string());
    names.reserve(nf.record_count);
    for (size_t i = 0; i < nf.record_count; ++i) {
      size_t off = nf.data_begin + i * nf.record_size;
      std::string proper = FixedString(nf, off, longname);
      names.push_back(!proper.empty() ? proper : FixedString(nf, off, bayer));
    }
  }

  std::vector<Star> stars;
  stars.reserve(f.record_count);
  for (size_t i = 0; i < f.record_count; ++i) {
    const size_t off = f.data_begin + i * f.record_size;
    Star star;
    star.source = "kstars";
    const double ra_h = ScaledValue(f, off, ra);
    const double dec_deg = ScaledValue(f, off, dec);
    SKYREG_REQUIRE(ra_h >= 0 && ra_h < 24 && std::abs(dec_deg) <= 90,
                   path.string() << ": byte " << off << " (record " << i + 1
                                 << "): RA/Dec out of range: " << ra_h << " h, " << dec_deg
                                 << " deg");
    star.ra_rad = ra_h * 15.0 * kDegToRad;
    star.dec_rad = dec_deg * kDegToRad;
    star.epoch_jyear = 1991.25;
    star.pmra_masyr = ScaledValue(f, off, dra);
    star.pmdec_masyr = ScaledValue(f, off, ddec);
    star.has_proper_motion = true;
    star.parallax_mas = ScaledValue(f, off, plx);
    star.has_parallax = star.parallax_mas > 0;
    if (!star.has_parallax) star.parallax_mas = 0;
    star.mag = ScaledValue(f, off, mag);
    if (bv) star.color_bv = ScaledValue(f, off, *bv);
    long long hd_number = hd ? f.reader.Signed(off + hd->offset, hd->size) : 0;
    star.id = hd_number > 0 ? "HD " + std::to_string(hd_number) : "KSB " + std::to_string(i + 1);
    if (!names.empty()) star.name = names[i];
    stars.push_back(std::move(star));
  }
  SKYREG_REQUIRE(!stars.empty(), path.string() << ": no star records found");
  return stars;
}

}  // namespace skyreg
