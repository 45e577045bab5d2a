// skyreg/catalog/readers.h: one reader per catalogue file format (see catalog.h for the
// formats, epochs, units and ids each produces).
//
// Every reader returns all the stars of the file in file order, or throws InputError naming the
// file, the 1-based line (byte offset for binary files), the field and what was expected. None
// of them skips a malformed line. Most callers want LoadCatalog() (catalog.h) instead.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "skyreg/catalog/star.h"

namespace skyreg {

// KStars stars.dat (text, "# Star catalog derived from the Hipparcos and Tycho ...").
std::vector<Star> ReadKStarsText(const std::filesystem::path& path);

// KStars binary star data (namedstars.dat / unnamedstars.dat). Names are taken from
// starnames.dat in the same directory when the file is namedstars.dat and that file exists
// (its records follow namedstars.dat record by record).
std::vector<Star> ReadKStarsBinary(const std::filesystem::path& path);

// CDS I/239 hip_main.dat.
std::vector<Star> ReadHipparcosMain(const std::filesystem::path& path);

// CDS I/311 hip2.dat.
std::vector<Star> ReadHipparcos2(const std::filesystem::path& path);

// CDS I/259 catalog.dat (Tycho-2 main catalogue).
std::vector<Star> ReadTycho2(const std::filesystem::path& path);

// CSV with a header row (see catalog.h). `default_epoch_jyear` <= 0 means: J2016.0 when Gaia
// column names are used, else J2000.0.
std::vector<Star> ReadStarCsv(const std::filesystem::path& path, double default_epoch_jyear = 0);

// Stellarium star files (stars_*.cat, the version-0 format of Stellarium <= 0.22): one file,
// or every stars_*.cat of a directory (the stars_hip_* side files excluded).
std::vector<Star> ReadStellarium(const std::filesystem::path& path);
// The .cat files ReadStellarium reads for `path` (sorted); {path} for a file.
std::vector<std::filesystem::path> StellariumFiles(const std::filesystem::path& path);
// True when `head` starts with a Stellarium star-file magic number.
bool IsStellariumMagic(std::string_view head);

// An astrometry.net index file (FITS: the star kd-tree and the tag-along magnitudes; Debian
// astrometry-data-tycho2: /usr/share/astrometry/index-tycho2-NN.*.fits), or a directory of them,
// of which the file with the most stars is read (the finest-scale index holds the others'
// stars). Positions as the index holds them (Tycho-2: mean positions at J2000.0), no proper
// motion (the index carries none); mag from the tag-along column (MAG_VT for Tycho-2); id
// "AN <INDEXID> #<row>".
std::vector<Star> ReadAstrometryNetIndex(const std::filesystem::path& path);
// The file ReadAstrometryNetIndex reads for `path`: path itself for a file; for a directory its
// index file with the most stars (empty when there is none).
std::filesystem::path AstrometryNetIndexFile(const std::filesystem::path& path);
// The band of the magnitudes ReadAstrometryNetIndex takes from `path`: "VT" for MAG_VT, "G" for
// MAG_G or PHOT_G_MEAN_MAG, "V" for MAG_V, else the column's name.
std::string AstrometryNetIndexBand(const std::filesystem::path& path);
// True when `path` is a FITS file with an astrometry.net star kd-tree.
bool IsAstrometryNetIndex(const std::filesystem::path& path);

namespace catalog_internal {

// Splits a whole file into lines (without "\n" or "\r\n"); `text` must outlive the views.
std::vector<std::string_view> SplitLines(std::string_view text);

// "path:line" for messages.
std::string WhereLine(const std::filesystem::path& path, size_t line_number);

}  // namespace catalog_internal
}  // namespace skyreg
