// Tests of the TAN-SIP WCS. The reference is astropy.wcs (Debian's /usr/bin/python3): the file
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

#include "eval/testing/calibrate_synthetic.h"
#include "skyreg/image/image_io.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

constexpr const char* kPython = "/usr/bin/python3";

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
    out << "import sys, warnings\n"
           "import numpy as np\n"
           "from astropy.io import fits\n"
           "from astropy.wcs import WCS\n"
           "warnings.simplefilter('ignore')\n"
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
    out << "import sys, warnings\n"
           "import numpy as np\n"
           "from astropy.io import fits\n"
           "from astropy.wcs import WCS\n"
           "warnings.simplefilter('ignore')\n"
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

}  // namespace
}  // namespace skyreg
