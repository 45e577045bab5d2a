// skyreg/catalog/star.h: the one star record every catalogue reader produces.
//
// Positions are ICRS (or the catalogue's realisation of it: Hipparcos/Tycho-2 frames are ICRS)
// at the catalogue epoch `epoch_jyear`; proper motion and parallax carry them to the observation
// epoch (sky module, through ERFA). Missing values: proper motion and parallax 0, with the flags
// has_proper_motion / has_parallax below saying whether the catalogue gave them; colour NaN.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

namespace skyreg {

struct Star {
  std::string source;          // catalogue: "kstars", "hip1", "hip2", "tycho2", "csv", "gaia"
  std::string id;              // identifier in that catalogue, e.g. "HIP 26311", "TYC 4774-952-1"
  std::string name;            // proper or Bayer/Flamsteed name when known, else empty
  double ra_rad = 0;           // ICRS right ascension at epoch_jyear
  double dec_rad = 0;          // ICRS declination at epoch_jyear
  double epoch_jyear = 2000.0; // Julian epoch of ra/dec (J2000.0 = 2000.0, Hipparcos 1991.25)
  double pmra_masyr = 0;       // proper motion in RA times cos(dec), mas/yr
  double pmdec_masyr = 0;      // proper motion in Dec, mas/yr
  double parallax_mas = 0;     // parallax, mas (0 when unknown)
  double rv_kms = 0;           // radial velocity, km/s (0 when unknown)
  double mag = 0;              // magnitude (V for kstars/Tycho VT-derived, Hp for Hipparcos, G...)
  double color_bv = std::numeric_limits<double>::quiet_NaN();  // B-V colour index, NaN unknown
  bool has_proper_motion = false;  // pmra/pmdec come from the catalogue (else 0 = unknown)
  bool has_parallax = false;       // parallax_mas comes from the catalogue and is > 0
};

}  // namespace skyreg
