// Cross-check of the sky model against astropy (an independent implementation built on the
// same IAU models): 1200 seeded random star/site/time/weather cases, written to a file,
// transformed by testdata/astropy_observed.py under /usr/bin/python3, and compared here.
// Skips (with the reason) only when /usr/bin/python3 or astropy is missing.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "skyreg/sky/observed.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

constexpr const char* kPython = "/usr/bin/python3";
constexpr int kCasesPerKind = 600;  // x2 kinds (without / with refraction) = 1200 cases

struct Case {
  std::string time_iso;
  Site site;
  Weather weather;
  EarthOrientation eop;
  Star star;
  AzEl probe;  // an observed direction for the inverse check
};

struct Reference {
  double az_deg, el_deg, cirs_ra_deg, cirs_dec_deg, tete_ra_deg, tete_dec_deg, inv_ra_deg,
      inv_dec_deg;
};

// Max and RMS of a set of differences.
struct Stats {
  double max = 0, sum_sq = 0;
  int count = 0;
  void Add(double v) {
    max = std::max(max, v);
    sum_sq += v * v;
    ++count;
  }
  double Rms() const { return count ? std::sqrt(sum_sq / count) : 0.0; }
  std::string Text() const {
    std::ostringstream os;
    os << std::fixed << std::setprecision(3) << "max " << max << " mas, rms " << Rms()
       << " mas over " << count;
    return os.str();
  }
};

double SeparationMas(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToMas;
}

std::vector<Case> MakeCases() {
  std::mt19937_64 rng(0x5eed5c1e);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const UtcTime start = ParseIsoUtc("1995-01-01T00:00:00Z");
  const double epochs[] = {2000.0, 1991.25, 2015.5, 2016.0};
  std::vector<Case> cases;
  for (int kind = 0; kind < 2; ++kind) {
    const bool refraction = kind == 1;
    for (int i = 0; i < kCasesPerKind; ++i) {
      Case c;
      c.time_iso = FormatIsoUtc(AddSeconds(start, uni(rng) * 35.0 * 365.25 * 86400.0), 6);
      c.site = Site{(uni(rng) * 360.0 - 180.0) * kDegToRad,
                    std::asin(uni(rng) * 1.96 - 0.98),
                    uni(rng) * 4500.0};
      if (refraction) {
        c.weather = Weather{
            500.0 + uni(rng) * 550.0, -30.0 + uni(rng) * 70.0, uni(rng), 0.4 + uni(rng) * 0.6};
      }
      c.eop = EarthOrientation{
          uni(rng) * 1.8 - 0.9, (uni(rng) - 0.5) * kArcsecToRad, (uni(rng) - 0.5) * kArcsecToRad};
      const ObservedFrame frame(c.site, ParseIsoUtc(c.time_iso), c.weather, c.eop);
      // Place the star at a chosen observed elevation: the inverse only picks the input, the
      // comparison is between the two forward transformations.
      const double min_el_deg = refraction ? 15.0 : -10.0;
      auto random_direction = [&] {
        return AzEl{uni(rng) * kTwoPi, (min_el_deg + uni(rng) * (89.5 - min_el_deg)) * kDegToRad};
      };
      const AzEl target = random_direction();
      const RaDec place = frame.ObservedToIcrs(target.az_rad, target.el_rad);
      c.star.ra_rad = place.ra_rad;
      c.star.dec_rad = place.dec_rad;
      c.star.epoch_jyear = epochs[i % 4];
      c.star.pmra_masyr = (uni(rng) - 0.5) * 1000.0;
      c.star.pmdec_masyr = (uni(rng) - 0.5) * 1000.0;
      if (i % 3 != 0) {  // a third without parallax (and then without radial velocity)
        c.star.parallax_mas = 0.5 + uni(rng) * 200.0;
        c.star.rv_kms = (uni(rng) - 0.5) * 200.0;
      }
      c.probe = random_direction();
      cases.push_back(c);
    }
  }
  return cases;
}

void WriteCases(const std::vector<Case>& cases, const std::string& path) {
  std::ofstream out(path);
  out << std::setprecision(17);
  out << "# time_iso dut1_s xp_arcsec yp_arcsec lon_deg lat_deg height_m pressure_hpa "
         "temperature_c rh wavelength_um ra_deg dec_deg epoch_jyear pmra_masyr pmdec_masyr "
         "parallax_mas rv_kms obs_az_deg obs_el_deg\n";
  for (const Case& c : cases) {
    out << c.time_iso << ' ' << c.eop.dut1_s << ' ' << c.eop.xp_rad * kRadToArcsec << ' '
        << c.eop.yp_rad * kRadToArcsec << ' ' << c.site.lon_rad * kRadToDeg << ' '
        << c.site.lat_rad * kRadToDeg << ' ' << c.site.height_m << ' ' << c.weather.pressure_hpa
        << ' ' << c.weather.temperature_c << ' ' << c.weather.relative_humidity << ' '
        << c.weather.wavelength_um << ' ' << c.star.ra_rad * kRadToDeg << ' '
        << c.star.dec_rad * kRadToDeg << ' ' << c.star.epoch_jyear << ' ' << c.star.pmra_masyr
        << ' ' << c.star.pmdec_masyr << ' ' << c.star.parallax_mas << ' ' << c.star.rv_kms << ' '
        << c.probe.az_rad * kRadToDeg << ' ' << c.probe.el_rad * kRadToDeg << '\n';
  }
}

// Runs the astropy script; returns its exit status and collects its output.
int RunPython(const std::string& args, std::string* output) {
  const std::string command = std::string(kPython) + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return -1;
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof(buffer), pipe)) output->append(buffer, n);
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Writes `cases`, runs the astropy script on them and reads its results; false (with `why`)
// when astropy is not importable (the caller skips) or the script failed (the caller fails).
bool RunAstropy(const std::vector<Case>& cases, std::vector<Reference>* refs, std::string* why,
                bool* skip) {
  const std::string script =
      std::string(SKYREG_SOURCE_DIR) + "/src/skyreg/sky/testdata/astropy_observed.py";
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("skyreg_sky_astropy_old_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string in_path = (dir / "cases.txt").string();
  const std::string out_path = (dir / "astropy.txt").string();
  WriteCases(cases, in_path);
  const int status =
      RunPython("'" + script + "' '" + in_path + "' '" + out_path + "'", why);
  *skip = status == 3;
  if (status == 0) {
    std::ifstream in(out_path);
    Reference r;
    while (in >> r.az_deg >> r.el_deg >> r.cirs_ra_deg >> r.cirs_dec_deg >> r.tete_ra_deg >>
           r.tete_dec_deg >> r.inv_ra_deg >> r.inv_dec_deg) {
      refs->push_back(r);
    }
  }
  std::filesystem::remove_all(dir);
  return status == 0 && refs->size() == cases.size();
}

// A 1910 plate (the M44 plate of ../shared/data/real is dated 1910-04-01): high-proper-motion
// stars seen from a mid-latitude site on that night. skyreg takes the pre-1960 time as UT and
// TT = UT + 32.184 s (sky/time.h). Checked against astropy twice: with the same convention
// (the implementation), and with the true Delta T (the approximation): for the second, astropy
// gets UTC' = UT - 21.78 s (so its TT = UT + 10.4 s, Delta T in 1910) and dUT1 = +21.78 s (so
// its UT1 is still the plate's UT).
TEST(SkyAstropy, PlateOf1910AgreesWithAstropyWithinTheStatedApproximation) {
  if (access(kPython, X_OK) != 0) GTEST_SKIP() << kPython << " not found (astropy check)";
  struct Known {
    const char* name;
    double ra_deg, dec_deg, pmra, pmdec, plx, rv;
  };
  // ICRS J2000 places and space motions (Hipparcos 2007 / SIMBAD values; any consistent set
  // will do: both sides get the same numbers).
  const Known stars[] = {
      {"Barnard's star", 269.452082, 4.693391, -798.58, 10328.12, 548.31, -110.6},
      {"61 Cyg A", 316.724802, 38.749414, 4164.2, 3249.99, 285.99, -65.97},
      {"Arcturus", 213.915300, 19.182410, -1093.39, -2000.06, 88.83, -5.19},
      {"Groombridge 1830", 178.244220, 37.718670, 4003.98, -5813.0, 109.99, -98.35},
      {"Kapteyn's star", 77.918988, -45.018417, 6506.05, -5731.39, 254.20, 245.19},
      {"eps Cnc (M44)", 130.096875, 19.544990, -36.6, -11.6, 5.5, 0.0},
  };
  std::vector<Case> same, true_dt;
  for (const char* when : {"1910-04-01T02:00:00Z", "1910-04-01T20:30:00Z"}) {
    for (const Known& k : stars) {
      Case c;
      c.time_iso = when;
      c.site = Site{-88.556 * kDegToRad, 42.570 * kDegToRad, 334.0};  // Yerkes Observatory
      c.star.id = k.name;
      c.star.ra_rad = k.ra_deg * kDegToRad;
      c.star.dec_rad = k.dec_deg * kDegToRad;
      c.star.pmra_masyr = k.pmra;
      c.star.pmdec_masyr = k.pmdec;
      c.star.parallax_mas = k.plx;
      c.star.rv_kms = k.rv;
      c.star.has_proper_motion = c.star.has_parallax = true;
      c.probe = AzEl{1.0, 0.7};
      same.push_back(c);
      Case t = c;
      t.time_iso = FormatIsoUtc(AddSeconds(ParseIsoUtc(when), -21.784), 6);
      t.eop.dut1_s = 21.784;  // astropy only: skyreg never sees this case's time
      true_dt.push_back(t);
    }
  }
  std::vector<Reference> ref_same, ref_true;
  std::string why;
  bool skip = false;
  if (!RunAstropy(same, &ref_same, &why, &skip)) {
    if (skip) GTEST_SKIP() << "astropy is not importable: " << why;
    FAIL() << "astropy script failed:\n" << why;
  }
  ASSERT_TRUE(RunAstropy(true_dt, &ref_true, &why, &skip)) << why;
  Stats vs_same, vs_true, approximation;
  for (size_t i = 0; i < same.size(); ++i) {
    const Case& c = same[i];
    const ObservedFrame frame(c.site, ParseIsoUtc(c.time_iso));
    ASSERT_EQ(frame.warnings().size(), 1u);
    EXPECT_NE(frame.warnings()[0].find("before 1960"), std::string::npos) << frame.warnings()[0];
    const RaDec app = frame.IcrsToApparent(c.star);
    const Eigen::Vector3d mine = IcrsFromRaDec(app.ra_rad, app.dec_rad);
    auto tete = [](const Reference& r) {
      return IcrsFromRaDec(r.tete_ra_deg * kDegToRad, r.tete_dec_deg * kDegToRad);
    };
    const Eigen::Vector3d enu = frame.ObservedDirInEnu(c.star);
    vs_same.Add(SeparationMas(mine, tete(ref_same[i])));
    vs_same.Add(SeparationMas(enu, EnuFromAzEl(ref_same[i].az_deg * kDegToRad,
                                               ref_same[i].el_deg * kDegToRad)));
    vs_true.Add(SeparationMas(mine, tete(ref_true[i])));
    vs_true.Add(SeparationMas(enu, EnuFromAzEl(ref_true[i].az_deg * kDegToRad,
                                               ref_true[i].el_deg * kDegToRad)));
    approximation.Add(SeparationMas(tete(ref_same[i]), tete(ref_true[i])));
    // Proper motion is applied to 1910, not left at J2000: Barnard's star has moved
    // 90 yr x 10.36 "/yr = 932" (the apparent place also holds ~50 yr x 90 yr of precession,
    // so compare the astrometric place instead).
    if (i == 0) {
      const RaDec astrometric =
          frame.ObservedToIcrs(frame.IcrsToObserved(c.star).az_rad,
                               frame.IcrsToObserved(c.star).el_rad);
      const double moved_arcsec =
          SeparationMas(IcrsFromRaDec(astrometric.ra_rad, astrometric.dec_rad),
                        IcrsFromRaDec(c.star.ra_rad, c.star.dec_rad)) / 1000.0;
      // 932" at the J2000 rate, less up to ~6" of perspective acceleration (rv -110 km/s: the
      // proper motion was smaller in 1910), +-0.55" of parallax.
      EXPECT_GT(moved_arcsec, 920.0);
      EXPECT_LT(moved_arcsec, 935.0);
    }
  }
  std::printf("1910 plate (skyreg - astropy): same convention %s; true Delta T %s; "
              "approximation alone (astropy vs astropy) %s\n",
              vs_same.Text().c_str(), vs_true.Text().c_str(), approximation.Text().c_str());
  // The 5 mas budget of the random-case test; the approximation itself must stay below the
  // 1 mas stated in sky/time.h.
  EXPECT_LE(vs_same.max, 5.0);
  EXPECT_LE(vs_true.max, 5.0);
  EXPECT_LE(approximation.max, 1.0);
}

TEST(SkyAstropy, AgreesWithAstropyOnRandomCases) {
  if (access(kPython, X_OK) != 0) {
    GTEST_SKIP() << kPython << " not found: the astropy cross-check needs Debian's python3 with "
                 << "python3-astropy (tools/install_deps.sh installs them)";
  }
  const std::string script =
      std::string(SKYREG_SOURCE_DIR) + "/src/skyreg/sky/testdata/astropy_observed.py";
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("skyreg_sky_astropy_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string in_path = (dir / "cases.txt").string();
  const std::string out_path = (dir / "astropy.txt").string();

  const std::vector<Case> cases = MakeCases();
  WriteCases(cases, in_path);
  std::string python_output;
  const int status =
      RunPython("'" + script + "' '" + in_path + "' '" + out_path + "'", &python_output);
  if (status == 3) {
    std::filesystem::remove_all(dir);
    GTEST_SKIP() << "astropy is not importable by " << kPython << ": " << python_output;
  }
  ASSERT_EQ(status, 0) << "astropy script failed:\n" << python_output;

  std::vector<Reference> refs;
  {
    std::ifstream in(out_path);
    Reference r;
    while (in >> r.az_deg >> r.el_deg >> r.cirs_ra_deg >> r.cirs_dec_deg >> r.tete_ra_deg >>
           r.tete_dec_deg >> r.inv_ra_deg >> r.inv_dec_deg) {
      refs.push_back(r);
    }
  }
  std::filesystem::remove_all(dir);
  ASSERT_EQ(refs.size(), cases.size()) << python_output;

  Stats observed_dry, observed_wet, cirs, apparent, inverse_dry, inverse_wet;
  for (size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    const Reference& r = refs[i];
    const ObservedFrame frame(c.site, ParseIsoUtc(c.time_iso), c.weather, c.eop);
    const bool wet = c.weather.RefractionOn();
    const Eigen::Vector3d mine = frame.ObservedDirInEnu(c.star);
    const Eigen::Vector3d theirs = EnuFromAzEl(r.az_deg * kDegToRad, r.el_deg * kDegToRad);
    // The refraction budget applies above 15 deg (astropy's elevation); all cases are there
    // by construction, up to proper motion.
    if (!wet || r.el_deg > 15.0)
      (wet ? observed_wet : observed_dry).Add(SeparationMas(mine, theirs));

    const RaDec my_cirs = frame.IcrsToCirs(c.star);
    cirs.Add(SeparationMas(IcrsFromRaDec(my_cirs.ra_rad, my_cirs.dec_rad),
                           IcrsFromRaDec(r.cirs_ra_deg * kDegToRad, r.cirs_dec_deg * kDegToRad)));
    const RaDec my_app = frame.IcrsToApparent(c.star);
    apparent.Add(
        SeparationMas(IcrsFromRaDec(my_app.ra_rad, my_app.dec_rad),
                      IcrsFromRaDec(r.tete_ra_deg * kDegToRad, r.tete_dec_deg * kDegToRad)));
    const RaDec my_inv = frame.ObservedToIcrs(c.probe.az_rad, c.probe.el_rad);
    (wet ? inverse_wet : inverse_dry)
        .Add(SeparationMas(IcrsFromRaDec(my_inv.ra_rad, my_inv.dec_rad),
                           IcrsFromRaDec(r.inv_ra_deg * kDegToRad, r.inv_dec_deg * kDegToRad)));
  }
  std::printf(
      "astropy cross-check (skyreg - astropy, angular separation):\n"
      "  observed, no refraction      %s\n"
      "  observed, refraction, >15deg %s\n"
      "  topocentric CIRS             %s\n"
      "  apparent vs astropy TETE     %s\n"
      "  inverse, no refraction       %s\n"
      "  inverse, refraction          %s\n",
      observed_dry.Text().c_str(),
      observed_wet.Text().c_str(),
      cirs.Text().c_str(),
      apparent.Text().c_str(),
      inverse_dry.Text().c_str(),
      inverse_wet.Text().c_str());
  // The budgets: 5 mas without refraction, 50 mas with it above 15 deg elevation.
  EXPECT_GE(observed_dry.count + observed_wet.count, 1000);
  EXPECT_LE(observed_dry.max, 5.0);
  EXPECT_LE(observed_wet.max, 50.0);
  EXPECT_LE(cirs.max, 5.0);
  EXPECT_LE(apparent.max, 5.0);
  EXPECT_LE(inverse_dry.max, 5.0);
  EXPECT_LE(inverse_wet.max, 50.0);
}

}  // namespace
}  // namespace skyreg
