// skyreg/catalog/deep_sky.h: deep-sky objects (NGC, IC, Messier) for annotations.
//
// The source is KStars' OpenNGC catalogue, as Debian's kstars-data installs it
// (/usr/share/kstars/OpenNGC.kscat: an SQLite database, table `cat`, ~14,000 objects of Mattia
// Verga's OpenNGC, CC-BY-SA 4.0), read at run time with SQLite (libsqlite3), read only. Per
// object: the primary name ("M 42", "NGC 1976", "IC 434"), the other names (`long_name`: common
// names and cross identifications, comma separated), the NGC/IC identifier, J2000 RA/Dec in
// degrees (OpenNGC's, taken as ICRS: the two differ by < 0.02 arcsec), the magnitude and the
// major/minor axes in arcminutes (NaN where the catalogue has none), KStars' object type.
// Entries that are not deep-sky objects (KStars types 0 and 1: stars; 17: multiple stars; 255:
// non-existent or duplicate entries) are left out.
// Failure: a file that is not such a database throws InputError naming it; an absent default
// file gives an empty list (annotations then carry no deep-sky objects).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace skyreg {

struct DeepSkyObject {
  std::string name;                // primary: "M 42", "NGC 1976", "IC 434"
  std::vector<std::string> names;  // name first, then the NGC/IC id and the other names, unique
  int type = 0;                    // KStars' type: 3 open cluster, 4 globular, 5 nebula, 6 planetary
                                   // nebula, 7 supernova remnant, 8 galaxy, 13 asterism, 14 galaxy
                                   // cluster, ...
  std::string catalog;             // "ngc" or "ic" by its identifier, else "other"
  double ra_deg = 0, dec_deg = 0;  // J2000 (ICRS)
  double mag = 0;                  // NaN when unknown
  double major_arcmin = 0;         // NaN when unknown
  double minor_arcmin = 0;
};

// /usr/share/kstars/OpenNGC.kscat (Debian kstars-data).
std::filesystem::path DefaultDeepSkyCatalogPath();

// The objects of an OpenNGC .kscat database, brightest first (unknown magnitudes last).
std::vector<DeepSkyObject> LoadDeepSkyCatalog(const std::filesystem::path& path);

// LoadDeepSkyCatalog(DefaultDeepSkyCatalogPath()), empty when the file is absent.
std::vector<DeepSkyObject> LoadDefaultDeepSkyCatalog();

}  // namespace skyreg
