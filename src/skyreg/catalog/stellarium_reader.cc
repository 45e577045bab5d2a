// Reader for Stellarium's star catalogue files (Debian stellarium-data 0.22:
// /usr/share/stellarium/stars/default/stars_<level>_<type>v<major>_<minor>.cat), written from the
// format as Stellarium's sources describe it (StelGeodesicGrid, ZoneArray, Star.hpp; no code
// taken):
//   Header: 8 x int32 in the writer's byte order: magic 0x835f040a (0x0a045f83 when the bytes are
//     swapped; 0x835f040b "native"), type (0 = Star1, 1 = Star2, 2 = Star3), major (0), minor,
//     level of the geodesic grid, mag_min (millimag), mag_range (millimag), mag_steps.
//   Then one uint32 star count per zone, 20 * 4^level zones, then the records zone by zone.
//   Zones: the geodesic grid subdivides the 20 faces of an icosahedron (corners (+-a, +-b, 0),
//     (0, +-a, +-b), (+-b, 0, +-a) with a = G b, b = 1/sqrt(1 + G^2), G the golden ratio; the
//     face list below), each triangle (c0, c1, c2) into children 4i+0 (c0, e2, e1),
//     4i+1 (e2, c1, e0), 4i+2 (e1, e0, c2), 4i+3 (e0, e1, e2), with e0 = |c1+c2|, e1 = |c2+c0|,
//     e2 = |c0+c1| (normalised). Each zone has centre = |c0+c1+c2|, axis0 = |north x centre|,
//     axis1 = centre x axis0, and a star's J2000 direction is |centre + (x0 axis0 + x1 axis1) s|
//     with s = S / MaxPosVal: S the largest |mu_i| / sqrt(1 - mu0^2 - mu1^2) over every corner
//     of every zone of the level (mu = the corner's components on axis0/axis1 after
//     subtracting the centre), MaxPosVal 2^31-1 (Star1), 2^19-1 (Star2), 2^17-1 (Star3).
//   Proper motion: the position moves by (dx0 axis0 + dx1 axis1) x 0.1 mas per year (in the
//     zone's tangent plane). Magnitude: V = (mag_min + mag * mag_range / mag_steps) / 1000.
//     B-V = bV * 4/127 - 0.5.
//   Records, packed little-endian bit fields (GCC layout, first field in the low bits):
//     Star1 (28 bytes): hip:24, componentIds:8, int32 x0, x1, uint8 bV, uint8 mag,
//       uint16 spInt, int32 dx0, dx1, plx (units 0.01 mas: Sirius' 37921 is 379.21 mas).
//     Star2 (10 bytes): x0:20, x1:20, dx0:14, dx1:14, bV:7, mag:5 (signed x/dx).
//     Star3 (6 bytes): x0:18, x1:18, bV:7, mag:5 (no proper motion).
// Proper motion: the dx0/dx1 of the version-0 files are known to be inconsistent with how they
// are decoded (Stellarium pull request "Store correct proper motion values in star catalog
// files"; decoded, Sirius gives (-616, -1277) mas/yr instead of Hipparcos' (-546, -1223), and
// the error grows away from a zone's centre). Stars with a HIP number take their proper motion
// from hip_pm.dat beside the .cat files (as Stellarium 0.22 does); the others keep the decoded
// values, which are only indicative (their typical size at V 9-10.5 is tens of mas/yr).
// Checked against KStars stars.dat (stellarium_test): bright stars within 0.1 arcsec in
// position, the magnitude step of the file (0.05 mag) and identical proper motions.
// Ids: "HIP <n>" for Star1 records with a Hipparcos number; every other star "STL J<hhmmss.ss>
// <+ddmmss.s>" from its J2000 position (stable across runs and file orderings).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <unordered_map>
#include <utility>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "skyreg/catalog/readers.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

constexpr uint32_t kMagic = 0x835f040a, kMagicSwapped = 0x0a045f83, kMagicNative = 0x835f040b;
constexpr int kMaxLevel = 7;  // 327680 zones; Stellarium's deepest files use level 7

using Vec3 = Eigen::Vector3d;

// The 12 icosahedron corners and 20 faces in Stellarium's order (StelGeodesicGrid).
std::array<Vec3, 12> IcosahedronCorners() {
  const double g = 0.5 * (1.0 + std::sqrt(5.0));
  const double b = 1.0 / std::sqrt(1.0 + g * g);
  const double a = b * g;
  return {Vec3(a, -b, 0), Vec3(a, b, 0),   Vec3(-a, b, 0),  Vec3(-a, -b, 0),
          Vec3(0, a, -b), Vec3(0, a, b),   Vec3(0, -a, b),  Vec3(0, -a, -b),
          Vec3(-b, 0, a), Vec3(b, 0, a),   Vec3(b, 0, -a),  Vec3(-b, 0, -a)};
}
constexpr int kFaces[20][3] = {{1, 0, 10}, {0, 1, 9},   {0, 9, 6},  {9, 8, 6},  {0, 7, 10},
                               {6, 7, 0},  {7, 6, 3},   {6, 8, 3},  {11, 10, 7}, {7, 3, 11},
                               {3, 2, 11}, {2, 3, 8},   {10, 11, 4}, {2, 4, 11}, {5, 4, 2},
                               {2, 8, 5},  {4, 1, 10},  {4, 5, 1},  {5, 9, 1},  {8, 9, 5}};

struct Zone {
  Vec3 center, axis0, axis1;
};

void Subdivide(int level, const Vec3& c0, const Vec3& c1, const Vec3& c2,
               std::vector<std::array<Vec3, 3>>* out) {
  if (level == 0) {
    out->push_back({c0, c1, c2});
    return;
  }
  const Vec3 e0 = (c1 + c2).normalized(), e1 = (c2 + c0).normalized(),
             e2 = (c0 + c1).normalized();
  Subdivide(level - 1, c0, e2, e1, out);
  Subdivide(level - 1, e2, c1, e0, out);
  Subdivide(level - 1, e1, e0, c2, out);
  Subdivide(level - 1, e0, e1, e2, out);
}

// Zones of a level in file order, and the level's position scale S (see the file comment).
std::vector<Zone> MakeZones(int level, double* scale) {
  const auto corners = IcosahedronCorners();
  std::vector<std::array<Vec3, 3>> triangles;
  triangles.reserve(20u << (2 * level));
  for (const auto& f : kFaces) Subdivide(level, corners[f[0]], corners[f[1]], corners[f[2]], &triangles);
  std::vector<Zone> zones;
  zones.reserve(triangles.size());
  *scale = 0;
  const Vec3 north(0, 0, 1);
  for (const auto& t : triangles) {
    Zone z;
    z.center = (t[0] + t[1] + t[2]).normalized();
    z.axis0 = north.cross(z.center).normalized();
    z.axis1 = z.center.cross(z.axis0);
    for (const Vec3& c : t) {
      const double mu0 = (c - z.center).dot(z.axis0), mu1 = (c - z.center).dot(z.axis1);
      const double f = 1.0 / std::sqrt(1.0 - mu0 * mu0 - mu1 * mu1);
      *scale = std::max({*scale, std::abs(mu0) * f, std::abs(mu1) * f});
    }
    zones.push_back(z);
  }
  return zones;
}

int64_t SignExtend(uint64_t value, int bits) {
  const uint64_t sign = uint64_t{1} << (bits - 1);
  value &= (uint64_t{1} << bits) - 1;
  return static_cast<int64_t>(value ^ sign) - static_cast<int64_t>(sign);
}

// Bits [first, first + count) of a little-endian record (count <= 32).
uint64_t Bits(const unsigned char* record, int first, int count) {
  uint64_t v = 0;
  for (int i = 0; i < count; ++i) {
    const int bit = first + i;
    v |= static_cast<uint64_t>((record[bit / 8] >> (bit % 8)) & 1u) << i;
  }
  return v;
}

uint32_t Word(const unsigned char* p, bool swapped) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  return swapped ? __builtin_bswap32(v) : v;
}

std::string PositionId(double ra_rad, double dec_rad) {
  double ra_h = WrapTwoPi(ra_rad) * kRadToDeg / 15.0;
  double dec = dec_rad * kRadToDeg;
  // Rounded to the printed precision first so that 59.995 s never prints as 60.00.
  long ra_cs = std::lround(ra_h * 360000.0) % (24L * 360000);
  long dec_ds = std::lround(std::abs(dec) * 36000.0);
  char buf[40];
  std::snprintf(buf, sizeof(buf), "STL J%02ld%02ld%05.2f%c%02ld%02ld%04.1f", ra_cs / 360000,
                ra_cs / 6000 % 60, (ra_cs % 6000) / 100.0, dec < 0 ? '-' : '+', dec_ds / 36000,
                dec_ds / 600 % 60, (dec_ds % 600) / 10.0);
  return buf;
}

// hip_pm.dat beside the .cat files (Stellarium 0.22: "HIP pmRA pmDE" in mas/yr, pmRA with
// cos dec, the Hipparcos values): HIP number -> proper motion. Empty when the file is absent.
std::unordered_map<int64_t, std::pair<double, double>> ReadHipProperMotions(
    const std::filesystem::path& path) {
  std::unordered_map<int64_t, std::pair<double, double>> out;
  if (!std::filesystem::exists(path)) return out;
  const std::string text = ReadFileToString(path);
  size_t line_number = 0;
  for (std::string_view line : catalog_internal::SplitLines(text)) {
    ++line_number;
    if (line.empty() || line[0] == '#') continue;
    long long hip = 0;
    double pmra = 0, pmdec = 0;
    const std::string copy(line);
    SKYREG_REQUIRE(std::sscanf(copy.c_str(), "%lld %lf %lf", &hip, &pmra, &pmdec) == 3 &&
                       std::isfinite(pmra) && std::isfinite(pmdec),
                   catalog_internal::WhereLine(path, line_number)
                       << ": expected 'HIP pmRA pmDE', got '" << line.substr(0, 60) << "'");
    out[hip] = {pmra, pmdec};
  }
  return out;
}

using HipPm = std::unordered_map<int64_t, std::pair<double, double>>;

void ReadOneFile(const std::filesystem::path& path, const HipPm& hip_pm,
                 std::vector<Star>* stars) {
  const std::string bytes = ReadFileToString(path);
  const std::string where = path.string();
  const auto* u = reinterpret_cast<const unsigned char*>(bytes.data());
  SKYREG_REQUIRE(bytes.size() >= 32, where << ": too short for a Stellarium star file ("
                                           << bytes.size() << " bytes, header is 32)");
  uint32_t magic;
  std::memcpy(&magic, u, 4);
  SKYREG_REQUIRE(magic == kMagic || magic == kMagicSwapped || magic == kMagicNative,
                 where << ": byte 0: not a Stellarium star catalogue (magic 0x" << std::hex
                       << magic << ")");
  const bool swapped = magic == kMagicSwapped;
  SKYREG_REQUIRE(!swapped, where << ": big-endian Stellarium star files are not supported");
  const uint32_t type = Word(u + 4, swapped), major = Word(u + 8, swapped);
  const uint32_t level = Word(u + 16, swapped);
  const int32_t mag_min = static_cast<int32_t>(Word(u + 20, swapped));
  const int32_t mag_range = static_cast<int32_t>(Word(u + 24, swapped));
  const int32_t mag_steps = static_cast<int32_t>(Word(u + 28, swapped));
  SKYREG_REQUIRE(type <= 2, where << ": byte 4: star record type " << type << ", expected 0..2");
  SKYREG_REQUIRE(major == 0, where << ": byte 8: file version " << major
                                   << " (only the version-0 files of Stellarium <= 0.22 are read)");
  SKYREG_REQUIRE(level <= kMaxLevel, where << ": byte 16: grid level " << level << ", expected 0.."
                                           << kMaxLevel);
  SKYREG_REQUIRE(mag_steps > 0 && mag_range > 0 && mag_range < 100000,
                 where << ": bytes 20-31: implausible magnitude scale (min " << mag_min << ", range "
                       << mag_range << ", steps " << mag_steps << ")");
  const size_t zone_count = size_t{20} << (2 * level);
  const size_t record_bytes = type == 0 ? 28 : type == 1 ? 10 : 6;
  const int max_pos = type == 0 ? 0x7FFFFFFF : type == 1 ? (1 << 19) - 1 : (1 << 17) - 1;
  SKYREG_REQUIRE(bytes.size() >= 32 + 4 * zone_count,
                 where << ": truncated zone table (" << zone_count << " zones at level " << level
                       << ")");
  uint64_t total = 0;
  for (size_t z = 0; z < zone_count; ++z) total += Word(u + 32 + 4 * z, swapped);
  const size_t data_begin = 32 + 4 * zone_count;
  SKYREG_REQUIRE(data_begin + total * record_bytes == bytes.size(),
                 where << ": zone table lists " << total << " stars of " << record_bytes
                       << " bytes, ending at byte " << data_begin + total * record_bytes
                       << ", but the file has " << bytes.size() << " bytes");
  double scale = 0;
  const std::vector<Zone> zones = MakeZones(static_cast<int>(level), &scale);
  const double s = scale / max_pos;
  constexpr double kPmUnitRad = 1e-4 * kArcsecToRad;  // 0.1 mas/yr
  size_t offset = data_begin;
  stars->reserve(stars->size() + total);
  for (size_t zi = 0; zi < zone_count; ++zi) {
    const Zone& z = zones[zi];
    const uint32_t count = Word(u + 32 + 4 * zi, swapped);
    for (uint32_t k = 0; k < count; ++k, offset += record_bytes) {
      const unsigned char* r = u + offset;
      int64_t x0, x1, dx0 = 0, dx1 = 0, bv, mag, hip = 0, plx = 0;
      if (type == 0) {
        hip = Bits(r, 0, 24);
        int32_t v[6];
        std::memcpy(&v[0], r + 4, 8);    // x0, x1
        std::memcpy(&v[2], r + 16, 12);  // dx0, dx1, plx
        x0 = v[0];
        x1 = v[1];
        dx0 = v[2];
        dx1 = v[3];
        plx = v[4];
        bv = r[12];
        mag = r[13];
      } else if (type == 1) {
        x0 = SignExtend(Bits(r, 0, 20), 20);
        x1 = SignExtend(Bits(r, 20, 20), 20);
        dx0 = SignExtend(Bits(r, 40, 14), 14);
        dx1 = SignExtend(Bits(r, 54, 14), 14);
        bv = static_cast<int64_t>(Bits(r, 68, 7));
        mag = static_cast<int64_t>(Bits(r, 75, 5));
      } else {
        x0 = SignExtend(Bits(r, 0, 18), 18);
        x1 = SignExtend(Bits(r, 18, 18), 18);
        bv = static_cast<int64_t>(Bits(r, 36, 7));
        mag = static_cast<int64_t>(Bits(r, 43, 5));
      }
      const Vec3 v = z.center + (static_cast<double>(x0) * z.axis0 + static_cast<double>(x1) * z.axis1) * s;
      const Vec3 u_star = v.normalized();
      Star star;
      star.source = "stellarium";
      star.ra_rad = WrapTwoPi(std::atan2(u_star.y(), u_star.x()));
      star.dec_rad = std::asin(std::clamp(u_star.z(), -1.0, 1.0));
      star.epoch_jyear = 2000.0;
      star.mag = (mag_min + static_cast<double>(mag) * mag_range / mag_steps) / 1000.0;
      star.color_bv = static_cast<double>(bv) * (4.0 / 127.0) - 0.5;
      if (type != 2) {
        // Tangent-plane velocity at the unnormalised point, turned into the star's own
        // east/north components.
        const Vec3 dv = (static_cast<double>(dx0) * z.axis0 + static_cast<double>(dx1) * z.axis1) *
                        kPmUnitRad;
        const Vec3 rate = (dv - dv.dot(u_star) * u_star) / v.norm();
        const Vec3 east(-std::sin(star.ra_rad), std::cos(star.ra_rad), 0);
        const Vec3 north = u_star.cross(east);
        star.pmra_masyr = rate.dot(east) / kArcsecToRad * 1000.0;
        star.pmdec_masyr = rate.dot(north) / kArcsecToRad * 1000.0;
        star.has_proper_motion = true;
      }
      if (plx > 0) {
        star.parallax_mas = static_cast<double>(plx) * 0.01;
        star.has_parallax = true;
      }
      if (hip > 0) {
        // The version-0 files' own dx0/dx1 disagree with Hipparcos (Sirius decodes as
        // (-616, -1277) mas/yr for (-546, -1223); a known defect of those files, which
        // Stellarium 0.22 works around with hip_pm.dat): take hip_pm.dat's value when it has
        // the star.
        if (auto it = hip_pm.find(hip); it != hip_pm.end()) {
          star.pmra_masyr = it->second.first;
          star.pmdec_masyr = it->second.second;
        }
      }
      star.id = hip > 0 ? "HIP " + std::to_string(hip) : PositionId(star.ra_rad, star.dec_rad);
      stars->push_back(std::move(star));
    }
  }
}

}  // namespace

bool IsStellariumMagic(std::string_view head) {
  if (head.size() < 4) return false;
  uint32_t magic;
  std::memcpy(&magic, head.data(), 4);
  return magic == kMagic || magic == kMagicSwapped || magic == kMagicNative;
}

std::vector<std::filesystem::path> StellariumFiles(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_directory(path, ec)) return {path};
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(path, ec)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_regular_file() && name.rfind("stars_", 0) == 0 && name.size() > 10 &&
        name.compare(name.size() - 4, 4, ".cat") == 0 && name.find("hip") == std::string::npos) {
      files.push_back(entry.path());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<Star> ReadStellarium(const std::filesystem::path& path) {
  const std::vector<std::filesystem::path> files = StellariumFiles(path);
  SKYREG_REQUIRE(!files.empty(), path.string() << ": no Stellarium stars_*.cat files");
  const HipPm hip_pm = ReadHipProperMotions(files.front().parent_path() / "hip_pm.dat");
  std::vector<Star> stars;
  for (const auto& file : files) ReadOneFile(file, hip_pm, &stars);
  SKYREG_REQUIRE(!stars.empty(), path.string() << ": no star records found");
  return stars;
}

}  // namespace skyreg
