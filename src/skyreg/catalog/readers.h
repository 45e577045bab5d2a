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

namespace catalog_internal {

// Splits a whole file into lines (without "\n" or "\r\n"); `text` must outlive the views.
std::vector<std::string_view> SplitLines(std::string_view text);

// "path:line" for messages.
std::string WhereLine(const std::filesystem::path& path, size_t line_number);

}  // namespace catalog_internal
}  // namespace skyreg
