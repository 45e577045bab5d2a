// skyreg/dropin/star_table.cc: see star_table.h.
#include "skyreg/dropin/star_table.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "skyreg/detect/centroid_list.h"
#include "skyreg/dropin/wcs_sky.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/cfitsio_api.h"
#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"

namespace skyreg {
namespace {

using dropin_internal::ParsedWcs;

std::string FitsMessage(int status) {
  char text[FLEN_STATUS] = {0};
  Cfitsio().fits_get_errstatus(status, text);
  return text;
}

class FitsFile {
 public:
  ~FitsFile() {
    int status = 0;
    if (file != nullptr) Cfitsio().fits_close_file(file, &status);
  }
  fitsfile* file = nullptr;
};

void Require(int status, const std::string& path, const std::string& what) {
  if (status != 0) throw InputError(path + ": " + what + " (cfitsio: " + FitsMessage(status) + ")");
}

// The first binary table of a file whose primary HDU holds no image (image/'s FITS facade,
// which checks the headers before cfitsio opens the file); null when there is none.
const FitsHduInfo* FindTable(const std::vector<FitsHduInfo>& hdus) {
  if (hdus.empty() || hdus.front().header.GetInt("NAXIS").value_or(-1) != 0) return nullptr;
  for (const FitsHduInfo& h : hdus) {
    if (h.binary_table) return &h;
  }
  return nullptr;
}

bool HasColumn(const FitsHduInfo& table, const std::string& name) {
  std::string wanted = name;
  std::transform(wanted.begin(), wanted.end(), wanted.begin(), ::toupper);
  for (int i = 1; i <= 999; ++i) {
    const std::optional<std::string> ttype = table.header.GetString("TTYPE" + std::to_string(i));
    if (!ttype) break;
    std::string t = *ttype;
    std::transform(t.begin(), t.end(), t.begin(), ::toupper);
    while (!t.empty() && t.back() == ' ') t.pop_back();
    if (t == wanted) return true;
  }
  return false;
}

// One FITS binary table of double (or int) columns, written through OutputFile.
struct Column {
  Column(std::string n, std::string u, bool i = false) : name(std::move(n)), unit(std::move(u)), integer(i) {}
  std::string name, unit;
  bool integer = false;
  std::vector<double> values;
};

void WriteTable(const std::string& path, const std::string& what, const std::vector<Column>& columns) {
  OutputFile output(path, what);
  output.RemoveTemporary();
  {
    FitsFile out;
    int status = 0;
    Cfitsio().fits_create_diskfile(&out.file, output.temporary().c_str(), &status);
    Require(status, path, "cannot create the " + what);
    long no_axes[1] = {0};
    Cfitsio().fits_create_img(out.file, BYTE_IMG, 0, no_axes, &status);
    std::vector<std::vector<char>> names, forms, units;
    std::vector<char*> ttype, tform, tunit;
    for (const Column& c : columns) {
      names.emplace_back(c.name.begin(), c.name.end());
      forms.push_back(c.integer ? std::vector<char>{'1', 'J'} : std::vector<char>{'1', 'D'});
      units.emplace_back(c.unit.begin(), c.unit.end());
    }
    for (size_t i = 0; i < columns.size(); ++i) {
      names[i].push_back('\0');
      forms[i].push_back('\0');
      units[i].push_back('\0');
      ttype.push_back(names[i].data());
      tform.push_back(forms[i].data());
      tunit.push_back(units[i].data());
    }
    const long long rows = columns.empty() ? 0 : static_cast<long long>(columns[0].values.size());
    Cfitsio().fits_create_tbl(out.file, BINARY_TBL, rows, static_cast<int>(columns.size()), ttype.data(),
                              tform.data(), tunit.data(), nullptr, &status);
    Require(status, path, "cannot create the table of the " + what);
    for (size_t i = 0; i < columns.size(); ++i) {
      if (rows == 0) break;
      std::vector<double> values = columns[i].values;
      Cfitsio().fits_write_col(out.file, TDOUBLE, static_cast<int>(i + 1), 1, 1, rows, values.data(), &status);
    }
    Require(status, path, "cannot write the " + what);
    Cfitsio().fits_close_file(out.file, &status);
    out.file = nullptr;
    Require(status, path, "cannot close the " + what);
  }
  output.Commit();
}

}  // namespace

bool IsStarTable(const std::string& path) {
  try {
    // Only a FITS file can hold one: a JPEG, PNG or TIFF is answered from its first bytes,
    // without opening cfitsio (~7 ms of a ~40 ms blind solve of a small JPEG; docs/startup.md).
    if (DetectImageFormat(path) != ImageFormat::kFits) return false;
    return FindTable(ReadFitsHdus(path)) != nullptr;
  } catch (const InputError&) {
    return false;
  }
}

StarTable ReadStarTable(const std::string& path, const StarTableOptions& options) {
  const std::vector<FitsHduInfo> hdus = ReadFitsHdus(path);
  const FitsHduInfo* table = FindTable(hdus);
  if (table == nullptr) throw InputError(path + ": no binary star table (X, Y) in the file");
  const long long rows = table->header.GetInt("NAXIS2").value_or(0);
  SKYREG_REQUIRE(rows <= 10000000, path << ": " << rows << " stars: more than the 10,000,000 a star list may hold");
  auto column = [&](const std::string& name, bool required) -> std::vector<double> {
    if (!HasColumn(*table, name)) {
      if (required) throw InputError(path + ": the star table has no column " + name);
      return {};
    }
    return ReadFitsColumn(path, table->hdu, name, 10000000);
  };
  const std::vector<double> x = column(options.x_column, true);
  const std::vector<double> y = column(options.y_column, true);
  const std::vector<double> flux = column("FLUX", false);
  const bool has_flux = !flux.empty();
  const bool has_sort = !options.sort_column.empty();
  const std::vector<double> sort_key = has_sort ? column(options.sort_column, true) : std::vector<double>{};
  const double primary_w = hdus.front().header.GetDouble("IMAGEW").value_or(0);
  const double primary_h = hdus.front().header.GetDouble("IMAGEH").value_or(0);
  const double table_w = table->header.GetDouble("IMAGEW").value_or(0);
  const double table_h = table->header.GetDouble("IMAGEH").value_or(0);
  StarTable t;
  t.width = options.width > 0 ? options.width : static_cast<int>(std::lround(table_w > 0 ? table_w : primary_w));
  t.height = options.height > 0 ? options.height : static_cast<int>(std::lround(table_h > 0 ? table_h : primary_h));
  SKYREG_REQUIRE(t.width > 0 && t.height > 0 && t.width <= 1000000 && t.height <= 1000000,
                 path << ": no image size (IMAGEW/IMAGEH in the header, or --width/--height)");
  std::vector<size_t> order(static_cast<size_t>(rows));
  std::iota(order.begin(), order.end(), 0);
  if (has_sort) {
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      return options.sort_ascending ? sort_key[a] < sort_key[b] : sort_key[a] > sort_key[b];
    });
  }
  // The stored (or sorted) order is the brightness order unless the stored fluxes say otherwise.
  CentroidList list;
  list.width = t.width;
  list.height = t.height;
  bool use_flux = has_flux && !has_sort;
  for (size_t rank = 0; rank < order.size(); ++rank) {
    const size_t i = order[rank];
    SKYREG_REQUIRE(std::isfinite(x[i]) && std::isfinite(y[i]), path << ": row " << i + 1 << " has a non-finite X or Y");
    list.u_px.push_back(x[i] - 1);  // FITS's 1-based pixels
    list.v_px.push_back(y[i] - 1);
    if (use_flux) {
      use_flux = std::isfinite(flux[i]);
      list.flux.push_back(flux[i]);
    }
  }
  if (!use_flux) list.flux.clear();  // a non-finite flux: the stored order stands
  t.detection = DetectionFromCentroids(list, path);
  return t;
}

void WriteXyTable(const std::string& path, const std::vector<double>& x_px, const std::vector<double>& y_px) {
  if (x_px.size() != y_px.size()) throw InputError(path + ": star list: " + std::to_string(x_px.size()) + " x values but " + std::to_string(y_px.size()) + " y values");
  std::vector<Column> c = {{"X", "pix"}, {"Y", "pix"}};
  c[0].values = x_px;
  c[1].values = y_px;
  WriteTable(path, "star list (.xyls)", c);
}

void WriteCorrTable(const std::string& path, const SolveResult& result, const WcsSolution& wcs, const Catalog& catalog) {
  const ParsedWcs sky(wcs.HeaderCards());
  std::vector<Column> c = {{"field_x", "pix"}, {"field_y", "pix"}, {"field_ra", "deg"}, {"field_dec", "deg"},
                           {"index_x", "pix"}, {"index_y", "pix"}, {"index_ra", "deg"}, {"index_dec", "deg"},
                           {"index_id", "", true}, {"field_id", "", true}, {"match_weight", ""}};
  for (const SolvedStar& s : result.stars) {
    if (s.outlier) continue;
    const double fx = s.measured_uv_px.x() + 1, fy = s.measured_uv_px.y() + 1;
    double fra = NAN, fdec = NAN, ix = NAN, iy = NAN;
    sky.ToSky(fx, fy, &fra, &fdec);
    const double ira = catalog.ra_rad(s.catalog_index) * 180 / M_PI, idec = catalog.dec_rad(s.catalog_index) * 180 / M_PI;
    sky.ToPixel(ira, idec, &ix, &iy);
    const double row[] = {fx, fy, fra, fdec, ix, iy, ira, idec, static_cast<double>(s.catalog_index),
                          static_cast<double>(s.detection_index), 1.0};
    for (size_t k = 0; k < c.size(); ++k) c[k].values.push_back(row[k]);
  }
  WriteTable(path, "correspondence table (.corr)", c);
}

void WriteRdlsTable(const std::string& path, const SolveResult& result, const WcsSolution& wcs, const Catalog& catalog) {
  const ParsedWcs sky(wcs.HeaderCards());
  double mag_max = -100;
  for (const SolvedStar& s : result.stars) mag_max = std::max(mag_max, s.mag);
  double ra0, dec0;
  SKYREG_REQUIRE(sky.ToSky((wcs.width + 1) / 2.0, (wcs.height + 1) / 2.0, &ra0, &dec0),
                 path << ": the WCS maps the image nowhere");
  // The cone: the farthest of a 9 x 9 grid of pixels (edges included) that the WCS maps; a
  // fisheye's corners may lie outside its projection's domain (no sky there).
  const double d2r = M_PI / 180;
  double max_angle_rad = 0;
  for (int j = 0; j <= 8; ++j) {
    for (int i = 0; i <= 8; ++i) {
      double ra1, dec1;
      if (!sky.ToSky(0.5 + wcs.width * i / 8.0, 0.5 + wcs.height * j / 8.0, &ra1, &dec1)) continue;
      const double cos_r = std::sin(dec0 * d2r) * std::sin(dec1 * d2r) +
                           std::cos(dec0 * d2r) * std::cos(dec1 * d2r) * std::cos((ra1 - ra0) * d2r);
      max_angle_rad = std::max(max_angle_rad, std::acos(std::clamp(cos_r, -1.0, 1.0)));
    }
  }
  const double radius_rad = std::min(max_angle_rad * 1.2, M_PI);
  std::vector<Column> c = {{"RA", "deg"}, {"DEC", "deg"}};
  for (uint32_t i : catalog.Cone(ra0 * d2r, dec0 * d2r, radius_rad, mag_max)) {
    const double ra = catalog.ra_rad(i) / d2r, dec = catalog.dec_rad(i) / d2r;
    double x, y;
    if (!sky.ToPixel(ra, dec, &x, &y) || x < 0.5 || y < 0.5 || x > wcs.width + 0.5 || y > wcs.height + 0.5) continue;
    c[0].values.push_back(ra);
    c[1].values.push_back(dec);
  }
  WriteTable(path, "reference star table (.rdls)", c);
}

}  // namespace skyreg
