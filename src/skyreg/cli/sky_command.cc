// `skyreg sky altaz` and `skyreg sky radec`: the sky model (sky/observed.h) on the command line.
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "skyreg/cli/command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/sky/observed.h"
#include "skyreg/util/error.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"

namespace skyreg::cli {
namespace {

// Options shared by both directions: where, when, weather, Earth orientation, output form.
struct FrameArgs {
  std::string site;  // "LON,LAT,H": degrees east, degrees, metres
  std::string time;  // ISO 8601 UTC
  Weather weather;
  double dut1_s = 0;
  double xp_arcsec = 0;
  double yp_arcsec = 0;
  bool json = false;
};

void AddFrameOptions(CLI::App* sub, FrameArgs* args) {
  sub->add_option("--site",
                  args->site,
                  "Site as LON,LAT,H: east longitude deg, geodetic latitude deg, height m "
                  "(WGS84)")
      ->required()
      ->check(SiteList());
  sub->add_option("--time", args->time, "UTC instant, ISO 8601, e.g. 2016-12-07T15:09:29Z")
      ->required()
      ->check(NonEmpty());
  sub->add_option("--pressure-hpa",
                  args->weather.pressure_hpa,
                  "Local pressure in hPa; 0 (default) turns refraction off")
      ->check(FiniteIn(0, 1500));
  sub->add_option("--temperature-c", args->weather.temperature_c, "Temperature, deg C")
      ->capture_default_str()
      ->check(FiniteIn(-150, 200));
  sub->add_option("--humidity", args->weather.relative_humidity, "Relative humidity, 0..1")
      ->capture_default_str()
      ->check(FiniteIn(0, 1));
  sub->add_option(
         "--wavelength-um", args->weather.wavelength_um, "Effective wavelength, micrometres")
      ->capture_default_str()
      ->check(FiniteIn(0.1, 1e6));
  sub->add_option("--dut1-s", args->dut1_s, "UT1 - UTC in seconds (IERS), default 0")
      ->check(FiniteIn(-1, 1));
  sub->add_option("--xp-arcsec", args->xp_arcsec, "Polar motion x in arcsec (IERS), default 0")
      ->check(FiniteIn(-10, 10));
  sub->add_option("--yp-arcsec", args->yp_arcsec, "Polar motion y in arcsec (IERS), default 0")
      ->check(FiniteIn(-10, 10));
  sub->add_flag("--json", args->json, "Print a JSON object instead of text");
}

ObservedFrame MakeFrame(const FrameArgs& args) {
  const std::vector<double> site = ParseDoubleList(args.site, 3, "--site LON,LAT,H");
  return ObservedFrame(
      Site{site[0] * kDegToRad, site[1] * kDegToRad, site[2]},
      ParseIsoUtc(args.time),
      args.weather,
      EarthOrientation{args.dut1_s, args.xp_arcsec * kArcsecToRad, args.yp_arcsec * kArcsecToRad});
}

nlohmann::json FrameJson(const ObservedFrame& frame) {
  const Site& site = frame.site();
  const Weather& w = frame.weather();
  return {{"site",
           {{"lon_deg", site.lon_rad * kRadToDeg},
            {"lat_deg", site.lat_rad * kRadToDeg},
            {"height_m", site.height_m}}},
          {"time_utc", FormatIsoUtc(frame.time(), 6)},
          {"observation_epoch_jyear", frame.epoch_jyear()},
          {"weather",
           {{"pressure_hpa", w.pressure_hpa},
            {"temperature_c", w.temperature_c},
            {"relative_humidity", w.relative_humidity},
            {"wavelength_um", w.wavelength_um}}},
          {"refraction", w.RefractionOn()},
          {"dut1_s", frame.earth_orientation().dut1_s},
          {"xp_arcsec", frame.earth_orientation().xp_rad * kRadToArcsec},
          {"yp_arcsec", frame.earth_orientation().yp_rad * kRadToArcsec}};
}

struct AltazArgs {
  FrameArgs frame;
  double ra_deg = 0, dec_deg = 0;
  double epoch_jyear = 2000.0;
  double pmra_masyr = 0, pmdec_masyr = 0, parallax_mas = 0, rv_kms = 0;
};

void RunAltaz(const AltazArgs& args) {
  SKYREG_REQUIRE(args.dec_deg >= -90 && args.dec_deg <= 90,
                 "--dec-deg must be within [-90, 90], got " << args.dec_deg);
  const ObservedFrame frame = MakeFrame(args.frame);
  Star star;
  star.ra_rad = WrapTwoPi(args.ra_deg * kDegToRad);
  star.dec_rad = args.dec_deg * kDegToRad;
  star.epoch_jyear = args.epoch_jyear;
  star.pmra_masyr = args.pmra_masyr;
  star.pmdec_masyr = args.pmdec_masyr;
  star.parallax_mas = args.parallax_mas;
  star.rv_kms = args.rv_kms;
  const AzEl az_el = frame.IcrsToObserved(star);
  const RaDec apparent = frame.IcrsToApparent(star);
  const RaDec cirs = frame.IcrsToCirs(star);
  if (args.frame.json) {
    nlohmann::json out = {{"az_deg", az_el.az_rad * kRadToDeg},
                          {"el_deg", az_el.el_rad * kRadToDeg},
                          {"zenith_distance_deg", 90.0 - az_el.el_rad * kRadToDeg},
                          {"apparent_ra_deg", apparent.ra_rad * kRadToDeg},
                          {"apparent_dec_deg", apparent.dec_rad * kRadToDeg},
                          {"cirs_ra_deg", cirs.ra_rad * kRadToDeg},
                          {"cirs_dec_deg", cirs.dec_rad * kRadToDeg},
                          {"input",
                           {{"ra_deg", args.ra_deg},
                            {"dec_deg", args.dec_deg},
                            {"epoch_jyear", args.epoch_jyear},
                            {"pmra_masyr", args.pmra_masyr},
                            {"pmdec_masyr", args.pmdec_masyr},
                            {"parallax_mas", args.parallax_mas},
                            {"rv_kms", args.rv_kms}}}};
    out["input"].update(FrameJson(frame));
    std::cout << std::setprecision(12) << out.dump(2) << "\n";
    return;
  }
  std::cout << std::fixed << std::setprecision(6) << "az_deg " << az_el.az_rad * kRadToDeg
            << "\nel_deg " << az_el.el_rad * kRadToDeg << "\napparent_ra_deg "
            << apparent.ra_rad * kRadToDeg << "\napparent_dec_deg " << apparent.dec_rad * kRadToDeg
            << "\n"
            << (frame.weather().RefractionOn() ? "(refraction on)\n"
                                               : "(no refraction: --pressure-hpa 0)\n");
}

struct RadecArgs {
  FrameArgs frame;
  double az_deg = 0, el_deg = 0;
};

void RunRadec(const RadecArgs& args) {
  SKYREG_REQUIRE(args.el_deg >= -90 && args.el_deg <= 90,
                 "--el-deg must be within [-90, 90], got " << args.el_deg);
  const ObservedFrame frame = MakeFrame(args.frame);
  const RaDec icrs = frame.ObservedToIcrs(args.az_deg * kDegToRad, args.el_deg * kDegToRad);
  if (args.frame.json) {
    nlohmann::json out = {{"ra_deg", icrs.ra_rad * kRadToDeg},
                          {"dec_deg", icrs.dec_rad * kRadToDeg},
                          {"frame", "astrometric ICRS at the observation epoch"},
                          {"input", {{"az_deg", args.az_deg}, {"el_deg", args.el_deg}}}};
    out["input"].update(FrameJson(frame));
    std::cout << std::setprecision(12) << out.dump(2) << "\n";
    return;
  }
  std::cout << std::fixed << std::setprecision(6) << "ra_deg " << icrs.ra_rad * kRadToDeg
            << "\ndec_deg " << icrs.dec_rad * kRadToDeg
            << "\n(astrometric ICRS at the observation epoch)\n";
}

}  // namespace

void AddSkyCommand(CLI::App& app, int& exit_code) {
  CLI::App* sky = app.add_subcommand(
      "sky", "Sky model (ERFA): ICRS <-> observed azimuth/elevation for a site and time");
  sky->require_subcommand(1);

  auto altaz_args = std::make_shared<AltazArgs>();
  CLI::App* altaz = sky->add_subcommand(
      "altaz", "Observed azimuth (from north through east) and elevation of an ICRS position");
  altaz->add_option("--ra-deg", altaz_args->ra_deg, "ICRS right ascension, deg [0, 360]")
      ->required()
      ->check(FiniteIn(0, 360));
  altaz->add_option("--dec-deg", altaz_args->dec_deg, "ICRS declination, deg")
      ->required()
      ->check(FiniteIn(-90, 90));
  altaz->add_option("--epoch-jyear",
                    altaz_args->epoch_jyear,
                    "Julian epoch of the position (default 2000.0; Hipparcos 1991.25)")
      ->check(FiniteIn(-10000, 10000));
  altaz->add_option("--pmra-masyr", altaz_args->pmra_masyr, "Proper motion RA*cos(dec), mas/yr")
      ->check(FiniteIn(-1e5, 1e5));
  altaz->add_option("--pmdec-masyr", altaz_args->pmdec_masyr, "Proper motion Dec, mas/yr")
      ->check(FiniteIn(-1e5, 1e5));
  altaz->add_option("--parallax-mas", altaz_args->parallax_mas, "Parallax, mas")->check(FiniteIn(-1e4, 1e4));
  altaz->add_option("--rv-kms", altaz_args->rv_kms, "Radial velocity, km/s")->check(FiniteIn(-1e5, 1e5));
  AddFrameOptions(altaz, &altaz_args->frame);
  altaz->callback([altaz_args, &exit_code]() {
    RunAltaz(*altaz_args);
    exit_code = kExitOk;
  });

  auto radec_args = std::make_shared<RadecArgs>();
  CLI::App* radec = sky->add_subcommand(
      "radec", "Astrometric ICRS RA/Dec of an observed azimuth/elevation (inverse of altaz)");
  radec->add_option("--az-deg", radec_args->az_deg, "Observed azimuth, deg (N=0, E=90), [-360, 360]")
      ->required()
      ->check(FiniteIn(-360, 360));
  radec->add_option("--el-deg", radec_args->el_deg, "Observed elevation, deg")
      ->required()
      ->check(FiniteIn(-90, 90));
  AddFrameOptions(radec, &radec_args->frame);
  radec->callback([radec_args, &exit_code]() {
    RunRadec(*radec_args);
    exit_code = kExitOk;
  });
}

}  // namespace skyreg::cli
