// Fuzz target for the WCS FITS path (calibrate/wcs_io.cc): AddWcsToFits reads the input as the
// FITS image that receives a WCS (HDU walk, NAXIS checks, the copy, keyword deletion) and
// writes the result; the seeds are 16 x 16 images, the size the fixed WCS below is for.
#include <cstdint>

#include "skyreg/calibrate/wcs.h"
#include "eval/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace skyreg;
  const auto path = fuzz::WriteInput(data, size, ".fits");
  static const WcsSolution wcs = [] {
    WcsSolution w;
    w.width = 16;
    w.height = 16;
    w.crpix1 = 8.5;
    w.crpix2 = 8.5;
    w.crval_ra_deg = 84.05;
    w.crval_dec_deg = -1.2;
    w.cd_deg << 1e-3, 0, 0, 1e-3;
    w.date_obs = "2016-12-07T15:09:29";
    return w;
  }();
  fuzz::Guarded([&] {
    AddWcsToFits(path.string(), path.parent_path() / "output.fits", wcs);
  });
  return 0;
}
