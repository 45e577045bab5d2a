// skyreg/dropin/wcs_sky.cc: see wcs_sky.h.
#include "skyreg/dropin/wcs_sky.h"

#include <wcslib/wcs.h>
#include <wcslib/wcshdr.h>

#include <cmath>

#include "skyreg/util/error.h"

namespace skyreg::dropin_internal {

ParsedWcs::ParsedWcs(const std::vector<std::string>& cards, const std::string& what) {
  std::string header;
  for (std::string card : cards) {
    card.resize(80, ' ');
    header += card;
  }
  header += std::string("END").append(77, ' ');
  int nreject = 0;
  const int status = wcspih(header.data(), static_cast<int>(header.size() / 80), WCSHDR_all, 0,
                            &nreject, &nwcs_, &wcs_);
  if (status != 0 || nwcs_ < 1) throw InputError(what + ": wcslib found no WCS in the header");
  if (wcsset(wcs_) != 0) throw InputError(what + ": wcslib refused the WCS");
}

ParsedWcs::~ParsedWcs() { wcsvfree(&nwcs_, &wcs_); }

bool ParsedWcs::ToSky(double p1, double p2, double* ra_deg, double* dec_deg) const {
  double pix[2] = {p1, p2}, img[2], phi, theta, world[2];
  int stat = 0;
  if (wcsp2s(wcs_, 1, 2, pix, img, &phi, &theta, world, &stat) != 0 || stat != 0) return false;
  *ra_deg = world[0];
  *dec_deg = world[1];
  return std::isfinite(world[0]) && std::isfinite(world[1]);
}

bool ParsedWcs::ToPixel(double ra_deg, double dec_deg, double* p1, double* p2) const {
  double world[2] = {ra_deg, dec_deg}, phi, theta, img[2], pix[2];
  int stat = 0;
  if (wcss2p(wcs_, 1, 2, world, &phi, &theta, img, pix, &stat) != 0 || stat != 0) return false;
  *p1 = pix[0];
  *p2 = pix[1];
  return std::isfinite(pix[0]) && std::isfinite(pix[1]);
}

double ParsedWcs::crpix(int i) const { return wcs_->crpix[i]; }
double ParsedWcs::crval(int i) const { return wcs_->crval[i]; }
double ParsedWcs::cd(int i, int j) const { return wcs_->lin.piximg[i * 2 + j]; }

}  // namespace skyreg::dropin_internal
