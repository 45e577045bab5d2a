// Tests of the TAN-SIP (and, for wide and fisheye lenses, ZEA/ARC/STG/SIN-SIP) WCS. The
// reference is astropy.wcs (Debian's /usr/bin/python3): the file
// written here is read by astropy, whose all_pix2world must agree with the internal model
// (pixel -> CamFromImg -> ENU -> ObservedToIcrs) to <= 0.02 px everywhere in the frame
// (issue 6). Skipped with a message when astropy is absent.
#include "skyreg/calibrate/wcs.h"

#include <fitsio.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <wcslib/wcshdr.h>
#include <wcslib/wcs.h>

#include "eval/testing/calibrate_synthetic.h"
#include "eval/testing/test_util.h"
#include "skyreg/image/image_io.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

constexpr const char* kPython = "/usr/bin/python3";
// The first lines of every astropy script here.
constexpr const char* kAstropyPreamble =
    "import sys, warnings\n"
    "import numpy as np\n"
    "from astropy.io import fits\n"
    "from astropy.wcs import WCS\n"
    "warnings.simplefilter('ignore')\n";

bool HaveAstropy() {
  static const bool have = [] {
    const std::string command = std::string(kPython) + " -c 'import astropy.wcs' >/dev/null 2>&1";
    return std::system(command.c_str()) == 0;
  }();
  return have;
}

std::filesystem::path TempPath(const std::string& name) {
  return std::filesystem::path(::testing::TempDir()) /
         ("skyreg_wcs_" + std::to_string(getpid()) + "_" + name);
}

ObservedFrame BeijingFrame(double pressure_hpa) {
  Site site;
  site.lon_rad = 116.4075 * kDegToRad;
  site.lat_rad = 39.904 * kDegToRad;
  site.height_m = 50;
  Weather weather;
  weather.pressure_hpa = pressure_hpa;
  weather.temperature_c = -5;
  return ObservedFrame(site, ParseIsoUtc("2016-12-20T15:30:00Z"), weather);
}

// A dense grid over the whole frame, pixel edges included (0-based).
std::vector<Eigen::Vector2d> FrameGrid(const Intrinsics& k, int nu, int nv) {
  std::vector<Eigen::Vector2d> grid;
  for (int iv = 0; iv < nv; ++iv) {
    for (int iu = 0; iu < nu; ++iu) {
      grid.push_back({-0.5 + k.width * iu / (nu - 1.0), -0.5 + k.height * iv / (nv - 1.0)});
    }
  }
  return grid;
}

// astropy's all_pix2world (origin 1: FITS pixels) of 0-based pixels, from HDU `hdu` of `path`.
std::vector<RaDec> AstropyPixToWorld(const std::filesystem::path& path,
                                     int hdu,
                                     const std::vector<Eigen::Vector2d>& uv0) {
  const auto script = TempPath("pix2world.py");
  const auto pixels = TempPath("pixels.txt");
  const auto world = TempPath("world.txt");
  {
    std::ofstream out(script);
    out << kAstropyPreamble <<
           "header = fits.getheader(sys.argv[1], ext=int(sys.argv[2]))\n"
           "w = WCS(header)\n"
           "assert (w.sip is not None) == header['CTYPE1'].endswith('-SIP')\n"
           "pix = np.loadtxt(sys.argv[3], ndmin=2)\n"
           "np.savetxt(sys.argv[4], w.all_pix2world(pix, 1), fmt='%.13f')\n";
  }
  {
    std::ofstream out(pixels);
    out.precision(10);
    for (const auto& uv : uv0) out << uv.x() + 1.0 << " " << uv.y() + 1.0 << "\n";  // FITS
  }
  const std::string command = std::string(kPython) + " " + script.string() + " " + path.string() +
                              " " + std::to_string(hdu) + " " + pixels.string() + " " +
                              world.string();
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  std::vector<RaDec> result;
  std::ifstream in(world);
  double ra_deg, dec_deg;
  while (in >> ra_deg >> dec_deg) result.push_back({ra_deg * kDegToRad, dec_deg * kDegToRad});
  std::filesystem::remove(script);
  std::filesystem::remove(pixels);
  std::filesystem::remove(world);
  return result;
}

// Largest disagreement, in local pixels, between astropy's sky positions and the model's.
double MaxDisagreementPx(const Intrinsics& k,
                         const Eigen::Quaterniond& cam_from_enu,
                         const ObservedFrame& frame,
                         const std::vector<Eigen::Vector2d>& grid,
                         const std::vector<RaDec>& astropy) {
  EXPECT_EQ(astropy.size(), grid.size());
  double worst = 0;
  for (size_t i = 0; i < std::min(grid.size(), astropy.size()); ++i) {
    const Eigen::Vector3d ray = k.CamFromImg(grid[i]);
    const AzEl az_el = AzElFromEnu(cam_from_enu.conjugate() * ray);
    const RaDec model = frame.ObservedToIcrs(az_el.az_rad, az_el.el_rad);
    const Eigen::Vector3d a = IcrsFromRaDec(model.ra_rad, model.dec_rad);
    const Eigen::Vector3d b = IcrsFromRaDec(astropy[i].ra_rad, astropy[i].dec_rad);
    const double angle = std::atan2(a.cross(b).norm(), a.dot(b));
    // Local pixel size: the smaller of the angles to the neighbouring pixels (conservative).
    const Eigen::Vector3d ru = k.CamFromImg(grid[i] + Eigen::Vector2d(1, 0));
    const Eigen::Vector3d rv = k.CamFromImg(grid[i] + Eigen::Vector2d(0, 1));
    const double pixel_rad = std::min(std::atan2(ray.cross(ru).norm(), ray.dot(ru)),
                                      std::atan2(ray.cross(rv).norm(), ray.dot(rv)));
    worst = std::max(worst, angle / pixel_rad);
  }
  return worst;
}

struct Camera {
  Intrinsics intrinsics;
  Eigen::Quaterniond cam_from_enu;
};

Camera PaperCamera() {
  const auto spec = calibrate_synthetic::PaperSpec();  // k1 = 0.3, off-centre principal point
  return {spec.truth, CamFromEnuFromMount(spec.pointing)};
}

Camera SmallWideCamera() {
  // 1280 x 960, fx 2400 px (half-diagonal 18 deg), barrel distortion ~4 px at the corners,
  // pointed at 35 deg elevation where differential refraction across the field is ~1'.
  Camera camera{Intrinsics::FromNominal(12.0, 5.0, 1280, 960), {}};
  camera.intrinsics.cx += 6.2;
  camera.intrinsics.cy -= 3.1;
  camera.intrinsics.k1 = -0.05;
  camera.intrinsics.p1 = 1e-4;
  camera.cam_from_enu = CamFromEnuFromMount({200 * kDegToRad, 35 * kDegToRad, 5 * kDegToRad});
  return camera;
}

TEST(FitTanSip, PaperCameraMeetsTheToleranceAndAstropyAgrees) {
  const Camera camera = PaperCamera();
  const ObservedFrame frame = BeijingFrame(1010);
  const WcsSolution wcs = FitTanSip(camera.intrinsics, camera.cam_from_enu, frame);
  SCOPED_TRACE(wcs.message);
  EXPECT_TRUE(wcs.meets_tolerance);
  EXPECT_LT(wcs.max_residual_px, 0.005);
  EXPECT_LT(wcs.check_max_residual_px, 0.005);
  EXPECT_LT(wcs.inverse_max_residual_px, 0.005);
  // k1 = 0.3 is a cubic term in pixels: order 2 cannot fit it, order 3 can.
  EXPECT_GE(wcs.sip_order, 3);
  // FITS is 1-based: CRPIX is the 0-based principal point + 1.
  EXPECT_DOUBLE_EQ(wcs.crpix1, camera.intrinsics.cx + 1);
  EXPECT_DOUBLE_EQ(wcs.crpix2, camera.intrinsics.cy + 1);
  // The CD matrix's scale is the pixel scale (1 / fx rad), to the 0.1 % of aberration and
  // refraction's scale change.
  EXPECT_NEAR(std::sqrt(std::abs(wcs.cd_deg.determinant())),
              kRadToDeg / camera.intrinsics.fx,
              1e-3 * kRadToDeg / camera.intrinsics.fx);
  // Parity: a normal image has east left (u toward decreasing RA) and north up, and skyreg's
  // FITS row 1 is the TOP row (v = 0, CONVENTIONS.md), so v grows toward decreasing Dec:
  // dRA/du < 0 and dDec/dv < 0 make det(CD) > 0.
  EXPECT_GT(wcs.cd_deg.determinant(), 0);

  if (!HaveAstropy())
    GTEST_SKIP() << "astropy not found in " << kPython << ": skipping the file check";
  const auto path = TempPath("paper.wcs");
  WriteWcsHeader(path.string(), wcs);
  if (std::getenv("SKYREG_KEEP_TEST_FILES"))
    std::filesystem::copy_file(
        path, "/tmp/skyreg_paper_example.wcs", std::filesystem::copy_options::overwrite_existing);
  const auto grid = FrameGrid(camera.intrinsics, 49, 40);
  const auto astropy = AstropyPixToWorld(path, 0, grid);
  const double worst_px =
      MaxDisagreementPx(camera.intrinsics, camera.cam_from_enu, frame, grid, astropy);
  EXPECT_LE(worst_px, 0.02) << "astropy vs model, worst over the frame";
  RecordProperty("paper_worst_px", std::to_string(worst_px));
  std::printf("paper camera: %s; astropy vs model worst %.5f px\n", wcs.message.c_str(), worst_px);
  std::filesystem::remove(path);
}

// WriteWcsHeader writes the header-only .wcs file by hand (wcs_io.cc says why: cfitsio's
// load); the reference is the same cards written by cfitsio itself (fits_create_img with
// NAXIS = 0, then fits_write_record, as WriteWcsHeader did before). cfitsio must read the hand
// written file as the same header, and astropy must find it standard-conforming
// (HDUList.verify('exception')) and map pixels to the sky exactly as from cfitsio's file.
TEST(FitTanSip, WcsHeaderFileReadsAsTheCfitsioWrittenOne) {
  const Camera camera = PaperCamera();
  const WcsSolution wcs = FitTanSip(camera.intrinsics, camera.cam_from_enu, BeijingFrame(1010));
  ASSERT_GE(wcs.sip_order, 3);
  const auto ours = TempPath("ours.wcs");
  const auto reference = TempPath("cfitsio.wcs");
  WriteWcsHeader(ours.string(), wcs);
  {
    std::filesystem::remove(reference);
    fitsfile* file = nullptr;
    int status = 0;
    fits_create_diskfile(&file, reference.c_str(), &status);
    fits_create_img(file, BYTE_IMG, 0, nullptr, &status);
    for (const std::string& card : wcs.HeaderCards())
      fits_write_record(file, card.c_str(), &status);
    fits_close_file(file, &status);
    ASSERT_EQ(status, 0) << "cfitsio writing the reference";
  }
  // FITS files are whole 2880-byte blocks.
  EXPECT_EQ(std::filesystem::file_size(ours) % 2880, 0u);

  // cfitsio reads both as the same records, in the same order, except the two COMMENT cards
  // cfitsio adds after EXTEND (the FITS reference).
  auto records = [](const std::filesystem::path& path) {
    fitsfile* file = nullptr;
    int status = 0;
    fits_open_diskfile(&file, path.c_str(), READONLY, &status);
    int n_keys = 0, more = 0;
    fits_get_hdrspace(file, &n_keys, &more, &status);
    std::vector<std::string> cards;
    for (int i = 1; i <= n_keys; ++i) {
      char card[FLEN_CARD] = {0};
      fits_read_record(file, i, card, &status);
      if (std::string(card).rfind("COMMENT   FITS (Flexible", 0) == 0 ||
          std::string(card).rfind("COMMENT   and Astrophysics", 0) == 0)
        continue;
      cards.push_back(card);
    }
    int hdus = 0;
    fits_get_num_hdus(file, &hdus, &status);
    EXPECT_EQ(hdus, 1) << path;
    fits_close_file(file, &status);
    EXPECT_EQ(status, 0) << "cfitsio reading " << path;
    return cards;
  };
  const std::vector<std::string> our_cards = records(ours);
  EXPECT_EQ(our_cards, records(reference));
  EXPECT_EQ(our_cards.size(), wcs.HeaderCards().size() + 4);  // + SIMPLE BITPIX NAXIS EXTEND

  if (!HaveAstropy()) {
    std::filesystem::remove(ours);
    std::filesystem::remove(reference);
    GTEST_SKIP() << "astropy not found in " << kPython << ": skipping the astropy check";
  }
  const auto script = TempPath("compare.py");
  {
    std::ofstream out(script);
    out << kAstropyPreamble <<
           "worlds = []\n"
           "for path in sys.argv[1:3]:\n"
           "    with fits.open(path) as hdul:\n"
           "        hdul.verify('exception')\n"
           "        assert len(hdul) == 1 and hdul[0].data is None\n"
           "        w = WCS(hdul[0].header)\n"
           "        assert w.sip is not None\n"
           "        width, height = hdul[0].header['IMAGEW'], hdul[0].header['IMAGEH']\n"
           "        u, v = np.meshgrid(np.linspace(0.5, width + 0.5, 33),\n"
           "                           np.linspace(0.5, height + 0.5, 27))\n"
           "        worlds.append(w.all_pix2world(np.c_[u.ravel(), v.ravel()], 1))\n"
           "d = worlds[0] - worlds[1]\n"
           "d[:, 0] = (d[:, 0] + 180) % 360 - 180\n"
           "print(np.abs(d).max())\n"
           "sys.exit(0 if np.abs(d).max() == 0 else 1)\n";
  }
  const std::string command =
      std::string(kPython) + " " + script.string() + " " + ours.string() + " " + reference.string();
  // Same cards, so astropy's sky positions must be identical (exit 0 only for a zero difference).
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  for (const auto& path : {ours, reference, script}) std::filesystem::remove(path);
}

TEST(FitTanSip, FitsImageCopyCarriesTheWcs) {
  const Camera camera = SmallWideCamera();
  const ObservedFrame frame = BeijingFrame(1010);
  const WcsSolution wcs = FitTanSip(camera.intrinsics, camera.cam_from_enu, frame);
  SCOPED_TRACE(wcs.message);
  EXPECT_TRUE(wcs.meets_tolerance);

  // A source image with a stale, wrong WCS that must be replaced.
  Image image(1280, 960);
  for (int v = 0; v < image.height; ++v) {
    for (int u = 0; u < image.width; ++u)
      image.at(u, v) = static_cast<float>((u * 7 + v * 3) % 1000);
  }
  const auto src = TempPath("src.fits");
  const auto dst = TempPath("dst.fits");
  WriteFitsU16(src,
               image,
               {{"CTYPE1", std::string("GLON-CAR"), "stale"},
                {"CD1_1", 1.0, "stale"},
                {"A_ORDER", 7LL, "stale"},
                {"OBJECT", std::string("test field"), "kept"}});
  AddWcsToFits(src.string(), dst.string(), wcs);
  const FitsHeader header = ReadFitsHeader(dst, 1);
  EXPECT_EQ(header.GetString("CTYPE1").value_or(""), "RA---TAN-SIP");
  EXPECT_EQ(header.GetInt("A_ORDER").value_or(-1), wcs.sip_order);
  EXPECT_EQ(header.GetString("OBJECT").value_or(""), "test field");
  int ctype1_count = 0;
  for (const auto& keyword : header.keywords()) ctype1_count += keyword.key == "CTYPE1";
  EXPECT_EQ(ctype1_count, 1);
  const Image copy = ReadImage(dst);
  EXPECT_EQ(copy.pixels, image.pixels);  // the data is copied untouched

  // In place, on a copy of the source.
  const auto in_place = TempPath("in_place.fits");
  std::filesystem::copy_file(src, in_place, std::filesystem::copy_options::overwrite_existing);
  AddWcsToFits(in_place.string(), in_place.string(), wcs);
  EXPECT_EQ(ReadFitsHeader(in_place, 1).GetString("CTYPE2").value_or(""), "DEC--TAN-SIP");

  // Size mismatch is bad input.
  Image small(64, 48);
  const auto wrong = TempPath("wrong.fits");
  WriteFitsU16(wrong, small);
  EXPECT_THROW(AddWcsToFits(wrong.string(), dst.string(), wcs), InputError);

  if (HaveAstropy()) {
    const auto grid = FrameGrid(camera.intrinsics, 41, 31);
    for (const auto& path : {dst, in_place}) {
      const auto astropy = AstropyPixToWorld(path, 0, grid);
      const double worst_px =
          MaxDisagreementPx(camera.intrinsics, camera.cam_from_enu, frame, grid, astropy);
      EXPECT_LE(worst_px, 0.02) << path;
      std::printf(
          "wide camera: %s; astropy vs model worst %.5f px\n", wcs.message.c_str(), worst_px);
    }
  } else {
    std::printf("astropy not found in %s: skipping the astropy check of the FITS copy\n", kPython);
  }
  if (!std::getenv("SKYREG_KEEP_TEST_FILES")) {
    for (const auto& path : {src, dst, in_place, wrong}) std::filesystem::remove(path);
  }
}

TEST(FitTanSip, DistortionFreeNarrowFieldNeedsLittleSip) {
  // No distortion, no refraction: the camera is a pinhole, which IS the TAN projection; only
  // aberration's tiny differential terms remain, so the fit needs at most order 2.
  Camera camera = PaperCamera();
  camera.intrinsics.k1 = 0;
  const WcsSolution wcs = FitTanSip(camera.intrinsics, camera.cam_from_enu, BeijingFrame(0));
  SCOPED_TRACE(wcs.message);
  EXPECT_TRUE(wcs.meets_tolerance);
  EXPECT_LE(wcs.sip_order, 2);
}

TEST(FitTanSip, RejectsBadOptions) {
  const Camera camera = PaperCamera();
  WcsFitOptions options;
  options.grid_u = 2;
  EXPECT_THROW(FitTanSip(camera.intrinsics, camera.cam_from_enu, BeijingFrame(0), options),
               InputError);
  options = {};
  options.max_sip_order = 0;
  EXPECT_THROW(FitTanSip(camera.intrinsics, camera.cam_from_enu, BeijingFrame(0), options),
               InputError);
}

// ---- Wide and fisheye cameras (issue 20 section 3): the simulator's scenarios ----

// astropy's all_pix2world of FITS pixels and all_world2pix of sky positions (degrees), from
// the primary header of `path`: returns {pix2world rows..., world2pix rows...} as (a, b) pairs.
std::vector<Eigen::Vector2d> AstropyBothWays(const std::filesystem::path& path,
                                             const std::vector<Eigen::Vector2d>& fits_pixels,
                                             const std::vector<Eigen::Vector2d>& radec_deg) {
  const auto script = TempPath("both.py");
  const auto in_pix = TempPath("in_pix.txt");
  const auto in_sky = TempPath("in_sky.txt");
  const auto out = TempPath("out.txt");
  {
    std::ofstream f(script);
    f << kAstropyPreamble <<
         "header = fits.getheader(sys.argv[1])\n"
         "w = WCS(header)\n"
         "assert w.sip is not None and w.wcs.ctype[0][:8] == header['CTYPE1'][:8]\n"
         "pix = np.loadtxt(sys.argv[2], ndmin=2)\n"
         "sky = np.loadtxt(sys.argv[3], ndmin=2)\n"
         "a = w.all_pix2world(pix, 1)\n"
         "b = w.all_world2pix(sky, 1, tolerance=1e-8, maxiter=200)\n"
         "np.savetxt(sys.argv[4], np.r_[a, b], fmt='%.13f')\n";
  }
  auto write = [](const std::filesystem::path& file, const std::vector<Eigen::Vector2d>& rows) {
    std::ofstream f(file);
    f.precision(15);
    for (const auto& r : rows) f << r.x() << " " << r.y() << "\n";
  };
  write(in_pix, fits_pixels);
  write(in_sky, radec_deg);
  const std::string command = std::string(kPython) + " " + script.string() + " " +
                              path.string() + " " + in_pix.string() + " " + in_sky.string() +
                              " " + out.string();
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  std::vector<Eigen::Vector2d> result;
  std::ifstream in(out);
  double a, b;
  while (in >> a >> b) result.push_back({a, b});
  for (const auto& f : {script, in_pix, in_sky, out}) std::filesystem::remove(f);
  return result;
}

// wcslib's own reading of the header cards (wcspih, SIP as wcslib's distortion) evaluating
// FITS pixels to the sky; NaN where it finds none.
std::vector<Eigen::Vector2d> WcslibPixToWorld(const std::vector<std::string>& cards,
                                              const std::vector<Eigen::Vector2d>& fits_pixels) {
  std::string header;
  for (const auto& card : cards) header += card;
  int nreject = 0, nwcs = 0;
  wcsprm* wcs = nullptr;
  EXPECT_EQ(wcspih(header.data(), static_cast<int>(header.size() / 80), WCSHDR_all, 0, &nreject,
                   &nwcs, &wcs),
            0);
  std::vector<Eigen::Vector2d> world(fits_pixels.size(), Eigen::Vector2d::Constant(std::nan("")));
  if (nwcs < 1) return world;
  EXPECT_EQ(wcsset(wcs), 0);
  for (size_t i = 0; i < fits_pixels.size(); ++i) {
    double pix[2] = {fits_pixels[i].x(), fits_pixels[i].y()}, img[2], phi, theta, w[2];
    int stat = 0;
    if (wcsp2s(wcs, 1, 2, pix, img, &phi, &theta, w, &stat) == 0 && stat == 0) world[i] = {w[0], w[1]};
  }
  wcsvfree(&nwcs, &wcs);
  return world;
}

// The target is 0.01 px everywhere in the usable frame (checked here on points not
// fitted, above 5 deg). The all-sky and meteor cameras reach it in ZPN-SIP; the diagonal
// fisheye at 35 deg elevation is held by refraction's non-radial growth near the horizon
// (docs/solve.md, "The WCS of a wide or fisheye camera"), its limits are the measured figures
// with a margin, well below what the TAN-SIP of order <= 5 written before gave.
struct WideCase {
  const char* scenario;
  const char* projection;  // CTYPE's projection expected
  double max_px;           // largest |WCS - model| and |WCS - truth|, astropy and wcslib
  double rms_px;           // their RMS
};

// For each scenario: the simulator's true camera (intrinsics, attitude, the rig's site, time
// and weather) fitted by FitTanSip, the .wcs written, then (1) astropy and wcslib map a dense
// grid of pixels NOT fitted (offset from the fit's grid and its midpoints; inside the image
// circle, above 5 deg elevation) to the sky and the model's pixel of that sky direction is
// compared with the grid pixel; (2) astropy maps every rendered star above 5 deg (the
// simulator's truth: its exact pixel and its observed place, turned back into ICRS) to a
// pixel, compared with the simulator's pixel.
void CheckWideScenario(const WideCase& c) {
  const Rig rig = ParseRig(simulate::ScenarioRig(c.scenario), c.scenario);
  const simulate::SimulationResult sim = simulate::SimulateRig(rig, testing::DefaultCatalog());
  ASSERT_EQ(sim.images.size(), 1u);
  const simulate::SimulatedImage& image = sim.images[0];
  const Intrinsics& k = image.true_intrinsics;
  const Eigen::Quaterniond& cam_from_enu = image.true_cam_from_enu;
  const ObservedFrame frame(SiteOf(rig), UtcOf(rig.exposures[0]), WeatherOf(rig),
                            EarthOrientationOf(rig));
  const WcsSolution wcs = FitTanSip(k, cam_from_enu, frame);
  SCOPED_TRACE(wcs.message);
  EXPECT_EQ(wcs.projection, c.projection);
  const auto path = TempPath(std::string(c.scenario) + ".wcs");
  WriteWcsHeader(path.string(), wcs);
  if (std::getenv("SKYREG_KEEP_TEST_FILES"))
    std::filesystem::copy_file(path, std::string("/tmp/skyreg_") + c.scenario + ".wcs",
                               std::filesystem::copy_options::overwrite_existing);

  // (1) the grid, 0-based pixels.
  std::vector<Eigen::Vector2d> grid, fits_grid;
  constexpr int kN = 80;
  for (int j = 0; j < kN; ++j) {
    for (int i = 0; i < kN; ++i) {
      const Eigen::Vector2d uv(-0.5 + k.width * (i + 0.37) / kN, -0.5 + k.height * (j + 0.61) / kN);
      if (!k.IsInImage(uv)) continue;
      const Eigen::Vector3d ray = k.CamFromImg(uv);
      if (!ray.allFinite() || AzElFromEnu(cam_from_enu.conjugate() * ray).el_rad < 5 * kDegToRad)
        continue;
      grid.push_back(uv);
      fits_grid.push_back(uv + Eigen::Vector2d(1, 1));
    }
  }
  ASSERT_GT(grid.size(), 1500u);
  // (2) the rendered stars above 5 deg.
  std::vector<Eigen::Vector2d> star_uv, star_radec_deg;
  for (const simulate::TruthStar& t : image.stars) {
    if (!t.star.in_image || t.companion || t.star.el_rad < 5 * kDegToRad) continue;
    const RaDec radec = frame.ObservedToIcrs(t.star.az_rad, t.star.el_rad);
    star_uv.push_back(t.star.uv_px);
    star_radec_deg.push_back({radec.ra_rad * kRadToDeg, radec.dec_rad * kRadToDeg});
  }
  ASSERT_GT(star_uv.size(), 100u);

  // The model's pixel of a sky position (degrees).
  auto model_pixel = [&](const Eigen::Vector2d& radec_deg) {
    const AzEl az_el = frame.IcrsToObserved(radec_deg.x() * kDegToRad, radec_deg.y() * kDegToRad);
    return k.ImgFromCam(cam_from_enu * EnuFromAzEl(az_el.az_rad, az_el.el_rad));
  };
  auto stats = [](const std::vector<double>& d) {
    double worst = 0, sum = 0;
    for (double x : d) {
      worst = std::max(worst, x);
      sum += x * x;
    }
    return std::pair<double, double>(worst, std::sqrt(sum / std::max<size_t>(1, d.size())));
  };
  std::vector<double> wcslib_vs_model;
  const auto wcslib = WcslibPixToWorld(wcs.HeaderCards(), fits_grid);
  for (size_t i = 0; i < grid.size(); ++i) {
    const Eigen::Vector2d m = wcslib[i].allFinite() ? model_pixel(wcslib[i]) : Eigen::Vector2d(1e9, 1e9);
    wcslib_vs_model.push_back((m - grid[i]).norm());
  }
  const auto [wcslib_max, wcslib_rms] = stats(wcslib_vs_model);
  EXPECT_LE(wcslib_max, c.max_px) << "wcslib vs the model over the usable frame";
  EXPECT_LE(wcslib_rms, c.rms_px) << "wcslib vs the model over the usable frame";
  std::printf("%s: %s\n  wcslib vs model (%zu grid points not fitted): max %.5f px rms %.5f px\n",
              c.scenario, wcs.message.c_str(), grid.size(), wcslib_max, wcslib_rms);
  if (!HaveAstropy()) {
    std::filesystem::remove(path);
    GTEST_SKIP() << "astropy not found in " << kPython << ": skipping the astropy check";
  }
  const auto both = AstropyBothWays(path, fits_grid, star_radec_deg);
  ASSERT_EQ(both.size(), grid.size() + star_uv.size());
  std::vector<double> astropy_vs_model, astropy_vs_truth;
  for (size_t i = 0; i < grid.size(); ++i) astropy_vs_model.push_back((model_pixel(both[i]) - grid[i]).norm());
  for (size_t i = 0; i < star_uv.size(); ++i)
    astropy_vs_truth.push_back((both[grid.size() + i] - Eigen::Vector2d(1, 1) - star_uv[i]).norm());
  const auto [model_max, model_rms] = stats(astropy_vs_model);
  const auto [truth_max, truth_rms] = stats(astropy_vs_truth);
  EXPECT_LE(model_max, c.max_px) << "astropy vs the model over the usable frame";
  EXPECT_LE(model_rms, c.rms_px) << "astropy vs the model over the usable frame";
  EXPECT_LE(truth_max, c.max_px) << "astropy vs the simulator's star pixels";
  EXPECT_LE(truth_rms, c.rms_px) << "astropy vs the simulator's star pixels";
  std::printf("  astropy vs model (the same points): max %.5f px rms %.5f px\n"
              "  astropy vs the simulator's truth (%zu stars above 5 deg): max %.5f px rms %.5f px\n",
              model_max, model_rms, star_uv.size(), truth_max, truth_rms);
  std::filesystem::remove(path);
}

// Measured (2026-12-24): ZPN-SIP order 6, max 0.0055 px, RMS 0.00083 px vs the model; vs
// truth 0.0052 / 0.00086 (ZEA-SIP order 9: 0.090 / 0.012).
TEST(FitTanSip, AllSkyEquisolidCircleIsZpnSipWithinTheTargetOfTheTruth) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  CheckWideScenario({"allsky", "ZPN", 0.01, 0.002});
}

// Measured: ZEA-SIP order 9, max 0.090 px, RMS 0.0052 px vs the model; vs truth 0.033 / 0.0055.
TEST(FitTanSip, DiagonalFisheyeIsZeaSipAgreeingWithTheTruth) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  CheckWideScenario({"fisheye-diagonal", "ZEA", 0.12, 0.008});
}

// A perspective lens TAN-SIP cannot hold (TAN-SIP order 9: 2.15 px max over the fitted grid;
// ZEA-SIP 0.43 px): ZPN-SIP order 9, max 0.0078 px, RMS 0.00092 px vs the model; vs truth
// 0.0069 / 0.00096.
TEST(FitTanSip, MeteorCameraTakesZpnSipWhereTanSipCannotHoldIt) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  CheckWideScenario({"meteor", "ZPN", 0.01, 0.002});
}

}  // namespace
}  // namespace skyreg
