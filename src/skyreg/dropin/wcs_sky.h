// (internal header of dropin) skyreg/dropin/wcs_sky.h: a FITS WCS header (TAN-SIP cards) as
// wcslib reads it, for evaluating pixels -> sky and sky -> pixels the way every FITS reader
// (astropy, astrometry.net, ds9) does. SIP is wcslib's own reading of the SIP keywords.
#pragma once

#include <string>
#include <vector>

struct wcsprm;

namespace skyreg::dropin_internal {

class ParsedWcs {
 public:
  // `cards`: 80-character header records without END. Throws InputError (naming `what`) when
  // wcslib finds no WCS in them or refuses it.
  explicit ParsedWcs(const std::vector<std::string>& cards, const std::string& what = "solved WCS");
  ~ParsedWcs();
  ParsedWcs(const ParsedWcs&) = delete;
  ParsedWcs& operator=(const ParsedWcs&) = delete;

  // Sky position (deg) of FITS pixel (p1, p2) (1-based); false where there is none.
  bool ToSky(double p1, double p2, double* ra_deg, double* dec_deg) const;
  // FITS pixel of a sky position; false where there is none.
  bool ToPixel(double ra_deg, double dec_deg, double* p1, double* p2) const;
  // The linear part as read: CRPIX, CRVAL (deg), CD = PC x CDELT (deg/px, row-major).
  double crpix(int i) const;
  double crval(int i) const;
  double cd(int i, int j) const;

 private:
  int nwcs_ = 0;
  wcsprm* wcs_ = nullptr;
};

}  // namespace skyreg::dropin_internal
