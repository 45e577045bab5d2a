// python/src/skyreg_module.cc: the `skyreg._skyreg` extension module (pybind11).
//
// A thin layer over the library calls the CLI makes; the Python package (python/skyreg/) wraps
// it into the public API (docs/python.md). Conventions:
//  - Images come in as numpy arrays of any dtype the readers accept (uint8/16/32, int8/16/32/64,
//    float32/64), 2-D (rows, columns) or colour 3-D: (rows, columns, 3|4) interleaved as
//    PNG/TIFF/JPEG store it, or (3, rows, columns) planar as a FITS cube; colour becomes Rec. 709
//    luminance exactly as the readers do (alpha ignored). Or as a path, read by ReadImage.
//  - Documents (solve results, registration results, rigs, hints) cross as JSON text and are
//    parsed on the Python side with the json module: the JSON schema of docs/solve.md and
//    docs/register.md is the one the Python objects mirror.
//  - skyreg::InputError becomes skyreg.InputError (a skyreg.Error and a ValueError),
//    InternalError skyreg.InternalError (a skyreg.Error, a RuntimeError), with the same message.
//  - Long calls release the GIL; between stages the GIL is taken back for PyErr_CheckSignals,
//    so Ctrl-C raises KeyboardInterrupt at the next stage boundary.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/detect.h"
#include "skyreg/image/image.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/luminance.h"  // the readers' conversion, so arrays convert the same way
#include "skyreg/sky/observed.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/units.h"
#include "skyreg/version.h"
#include "skyreg_bindings.h"

namespace py = pybind11;

namespace skyreg::python {

void CheckSignals() {
  py::gil_scoped_acquire gil;
  if (PyErr_CheckSignals() != 0) throw py::error_already_set();
}

namespace {


// Converts an array of element type T (any strides) into an Image. Layout: 2-D grey,
// (rows, cols, C) interleaved colour (C = 3 or 4), or (3, rows, cols) planar colour.
template <typename T>
Image ConvertTyped(const py::array& input) {
  auto a = py::array_t<T, py::array::forcecast>::ensure(input);
  SKYREG_REQUIRE(a, "image array: cannot view as " << py::cast<std::string>(py::dtype::of<T>().attr("name")));
  const int nd = static_cast<int>(a.ndim());
  if (nd == 2) {
    const auto view = a.template unchecked<2>();
    const py::ssize_t rows = view.shape(0), cols = view.shape(1);
    SKYREG_REQUIRE(rows > 0 && cols > 0, "image array: shape (" << rows << ", " << cols
                                                                << ") has no pixels");
    Image image(static_cast<int>(cols), static_cast<int>(rows));
    py::gil_scoped_release release;
    for (py::ssize_t v = 0; v < rows; ++v) {
      float* row = image.pixels.data() + static_cast<size_t>(v) * cols;
      for (py::ssize_t u = 0; u < cols; ++u) row[u] = static_cast<float>(view(v, u));
    }
    return image;
  }
  const auto view = a.template unchecked<3>();
  const py::ssize_t d0 = view.shape(0), d1 = view.shape(1), d2 = view.shape(2);
  if (d2 == 3 || d2 == 4) {  // interleaved (rows, cols, channels), alpha ignored
    SKYREG_REQUIRE(d0 > 0 && d1 > 0, "image array: shape (" << d0 << ", " << d1 << ", " << d2
                                                            << ") has no pixels");
    Image image(static_cast<int>(d1), static_cast<int>(d0));
    py::gil_scoped_release release;
    for (py::ssize_t v = 0; v < d0; ++v) {
      float* row = image.pixels.data() + static_cast<size_t>(v) * d1;
      for (py::ssize_t u = 0; u < d1; ++u) {
        row[u] = Luminance(static_cast<float>(view(v, u, 0)), static_cast<float>(view(v, u, 1)),
                           static_cast<float>(view(v, u, 2)));
      }
    }
    return image;
  }
  SKYREG_REQUIRE(d0 == 3, "image array: a 3-D array must be (rows, columns, 3 or 4) colour or "
                          "(3, rows, columns) planar colour, got shape ("
                              << d0 << ", " << d1 << ", " << d2 << ")");
  SKYREG_REQUIRE(d1 > 0 && d2 > 0, "image array: shape (3, " << d1 << ", " << d2
                                                             << ") has no pixels");
  Image image(static_cast<int>(d2), static_cast<int>(d1));
  py::gil_scoped_release release;
  for (py::ssize_t v = 0; v < d1; ++v) {
    float* row = image.pixels.data() + static_cast<size_t>(v) * d2;
    for (py::ssize_t u = 0; u < d2; ++u) {
      row[u] = Luminance(static_cast<float>(view(0, v, u)), static_cast<float>(view(1, v, u)),
                         static_cast<float>(view(2, v, u)));
    }
  }
  return image;
}

// The image's size from the array's shape, in 64 bits, against the pixel limit of the file
// readers (kMaxImagePixels, docs/limits.md), before any element is read or copied: a dimension
// of 2^32 or more used to be truncated to int and read out of bounds, and a huge array skipped
// the limit (and a forcecast copy of it would be allocated first).
void CheckArraySize(const py::array& array) {
  const int nd = static_cast<int>(array.ndim());
  long long rows = 0, cols = 0;
  if (nd == 2) {
    rows = array.shape(0), cols = array.shape(1);
  } else if (array.shape(2) == 3 || array.shape(2) == 4) {
    rows = array.shape(0), cols = array.shape(1);
  } else {
    rows = array.shape(1), cols = array.shape(2);  // (3, rows, cols); other shapes fail later
  }
  if (rows <= 0 || cols <= 0) return;  // "has no pixels", said by the conversion
  const double pixels = static_cast<double>(rows) * static_cast<double>(cols);
  SKYREG_REQUIRE(pixels <= static_cast<double>(kMaxImagePixels),
                 "image array: " << rows << " rows x " << cols << " columns = "
                                 << static_cast<unsigned long long>(pixels)
                                 << " pixels, more than skyreg's limit of " << kMaxImagePixels
                                 << " pixels per image (docs/limits.md)");
}

}  // namespace

Image ImageFromArray(const py::array& array) {
  const int nd = static_cast<int>(array.ndim());
  SKYREG_REQUIRE(nd == 2 || nd == 3, "image array: expected a 2-D (rows, columns) or 3-D colour "
                                     "array, got "
                                         << nd << " dimensions");
  CheckArraySize(array);
  const py::dtype dt = array.dtype();
  const char kind = dt.kind();
  const size_t size = dt.itemsize();
  if (kind == 'f') {
    if (size == 4) return ConvertTyped<float>(array);
    if (size == 8) return ConvertTyped<double>(array);
  } else if (kind == 'u') {
    if (size == 1) return ConvertTyped<uint8_t>(array);
    if (size == 2) return ConvertTyped<uint16_t>(array);
    if (size == 4) return ConvertTyped<uint32_t>(array);
    if (size == 8) return ConvertTyped<uint64_t>(array);
  } else if (kind == 'i') {
    if (size == 1) return ConvertTyped<int8_t>(array);
    if (size == 2) return ConvertTyped<int16_t>(array);
    if (size == 4) return ConvertTyped<int32_t>(array);
    if (size == 8) return ConvertTyped<int64_t>(array);
  } else if (kind == 'b') {
    return ConvertTyped<uint8_t>(array);
  }
  SKYREG_REQUIRE(false, "image array: dtype " << py::cast<std::string>(dt.attr("name"))
                                              << " is not an image type (expected uint8/16/32, "
                                                 "int16/32, float32/64)");
  return {};
}

Image ImageFromObject(const py::object& source, int hdu) {
  if (py::isinstance<py::str>(source) || py::hasattr(source, "__fspath__")) {
    const std::string path = py::str(py::module_::import("os").attr("fspath")(source));
    ReadImageOptions options;
    options.hdu = hdu;
    py::gil_scoped_release release;
    return ReadImage(path, options);
  }
  py::array array = py::array::ensure(source);
  SKYREG_REQUIRE(array, "image: expected a numpy array or a path, got "
                            << py::str(py::type::of(source)).cast<std::string>());
  return ImageFromArray(array);
}

py::array_t<float> ArrayFromImage(const Image& image) {
  py::array_t<float> out({image.height, image.width});
  std::copy(image.pixels.begin(), image.pixels.end(), out.mutable_data());
  return out;
}

py::object JsonToPython(const nlohmann::json& document) {
  return py::module_::import("json").attr("loads")(document.dump());
}

nlohmann::json PythonToJson(const py::object& object) {
  // numpy scalars and arrays go through tolist(); anything else json cannot write is a TypeError.
  py::cpp_function fallback([](const py::object& o) -> py::object {
    if (py::hasattr(o, "tolist")) return o.attr("tolist")();
    throw py::type_error("not JSON serialisable: " + py::str(py::type::of(o)).cast<std::string>());
  });
  const std::string text =
      py::str(py::module_::import("json").attr("dumps")(object, py::arg("default") = fallback));
  return ParseJson(text, "a Python value");
}

namespace {

// One column of DetectionResult: its numpy array from the stars, and back (for unpickling).
struct StarColumnField {
  const char* name;
  py::array (*column)(const std::vector<DetectedStar>& stars);
  void (*restore)(const py::handle& column, std::vector<DetectedStar>& stars);
  const char* doc;  // the property's docstring (detect/detect.h DetectedStar)
};

template <auto Member>
using StarColumnType = std::conditional_t<
    std::is_same_v<std::remove_cvref_t<decltype(std::declval<DetectedStar>().*Member)>, int>,
    int32_t, std::remove_cvref_t<decltype(std::declval<DetectedStar>().*Member)>>;

template <auto Member>
py::array StarColumn(const std::vector<DetectedStar>& stars) {
  using T = StarColumnType<Member>;
  py::array_t<T> out(static_cast<py::ssize_t>(stars.size()));
  T* data = out.mutable_data();
  for (size_t i = 0; i < stars.size(); ++i) data[i] = static_cast<T>(stars[i].*Member);
  return out;
}

template <auto Member>
void RestoreStarColumn(const py::handle& column, std::vector<DetectedStar>& stars) {
  using T = StarColumnType<Member>;
  const auto a = py::array_t<T, py::array::forcecast>::ensure(column);
  SKYREG_REQUIRE(a && a.ndim() == 1, "DetectionResult pickle: a column is not a 1-D array");
  const size_t n = static_cast<size_t>(a.shape(0));
  if (stars.empty()) stars.resize(n);
  SKYREG_REQUIRE(stars.size() == n, "DetectionResult pickle: columns differ in length");
  for (size_t i = 0; i < n; ++i) stars[i].*Member = a.at(static_cast<py::ssize_t>(i));
}

#define SKYREG_STAR_COLUMN(field, doc) \
  StarColumnField{#field, &StarColumn<&DetectedStar::field>, &RestoreStarColumn<&DetectedStar::field>, doc}
const StarColumnField kStarColumns[] = {
    SKYREG_STAR_COLUMN(u_px, "Column of each star's centroid, px (0-based pixel centres)."),
    SKYREG_STAR_COLUMN(v_px, "Row of each star's centroid, px (0-based pixel centres)."),
    SKYREG_STAR_COLUMN(position_sigma_px, "1-sigma centroid uncertainty per axis, px."),
    SKYREG_STAR_COLUMN(flux_adu, "Background-subtracted flux, ADU."),
    SKYREG_STAR_COLUMN(flux_sigma_adu, "1-sigma flux uncertainty, ADU."),
    SKYREG_STAR_COLUMN(peak_adu, "Peak pixel above the background, ADU."),
    SKYREG_STAR_COLUMN(background_adu, "Local background level, ADU."),
    SKYREG_STAR_COLUMN(snr, "Signal-to-noise ratio of the flux."),
    SKYREG_STAR_COLUMN(detection_sigma, "Matched-filter peak in noise sigmas."),
    SKYREG_STAR_COLUMN(fwhm_px, "Full width at half maximum, px."),
    SKYREG_STAR_COLUMN(ellipticity, "1 - minor/major axis of the second moments."),
    SKYREG_STAR_COLUMN(theta_rad, "Major-axis angle from +u toward +v, radians."),
    SKYREG_STAR_COLUMN(area_px, "Pixels above the threshold in the star's region."),
    SKYREG_STAR_COLUMN(flags, "FLAG_* bits (saturated, blended, edge, too sharp, fit failed, extended)."),
};
#undef SKYREG_STAR_COLUMN

// Every field of a DetectionSummary, for its pickle state (a dict of the field names).
template <typename S, typename F>
void ForEachSummaryField(S& s, F&& f) {
  f("width", s.width); f("height", s.height); f("background_adu", s.background_adu);
  f("noise_adu", s.noise_adu); f("psf_fwhm_px", s.psf_fwhm_px);
  f("psf_fwhm_estimated", s.psf_fwhm_estimated); f("saturation_adu", s.saturation_adu);
  f("filter_noise_scale", s.filter_noise_scale); f("regions", s.regions);
  f("candidates", s.candidates); f("candidates_dropped", s.candidates_dropped);
  f("stars", s.stars); f("rejected_small", s.rejected_small);
  f("rejected_sharp", s.rejected_sharp); f("rejected_extended", s.rejected_extended);
  f("blended", s.blended); f("saturated", s.saturated); f("threads", s.threads);
  f("time_background_ms", s.time_background_ms); f("time_filter_ms", s.time_filter_ms);
  f("time_segment_ms", s.time_segment_ms); f("time_measure_ms", s.time_measure_ms);
  f("time_total_ms", s.time_total_ms); f("message", s.message);
}

py::dict SummaryState(const DetectionSummary& s) {
  py::dict d;
  ForEachSummaryField(s, [&](const char* name, const auto& value) { d[name] = value; });
  return d;
}

DetectionSummary SummaryFromState(const py::dict& d) {
  DetectionSummary s;
  ForEachSummaryField(s, [&](const char* name, auto& value) {
    SKYREG_REQUIRE(d.contains(name), "DetectionSummary pickle: no field " << name);
    value = d[name].template cast<std::remove_cvref_t<decltype(value)>>();
  });
  return s;
}

// Keyword arguments of an observing frame shared by altaz/radec.
ObservedFrame MakeFrame(const std::vector<double>& site, const std::string& time,
                        double pressure_hpa, double temperature_c, double humidity,
                        double wavelength_um, double dut1_s) {
  SKYREG_REQUIRE(site.size() == 3, "site: expected (lon_deg, lat_deg, height_m), got "
                                       << site.size() << " values");
  Site s{site[0] * kDegToRad, site[1] * kDegToRad, site[2]};
  s.Check();
  Weather w{pressure_hpa, temperature_c, humidity, wavelength_um};
  w.Check();
  EarthOrientation eo;
  eo.dut1_s = dut1_s;
  eo.Check();
  return ObservedFrame(s, ParseIsoUtc(time), w, eo);
}

void BindDetection(py::module_& m) {
  py::enum_<CentroidMethod>(m, "CentroidMethod")
      .value("windowed", CentroidMethod::kWindowed)
      .value("fit", CentroidMethod::kGaussianFit)
      .value("auto", CentroidMethod::kAuto);

  py::class_<DetectionOptions>(m, "DetectionOptions")
      .def(py::init<>())
      .def_readwrite("threshold_sigma", &DetectionOptions::threshold_sigma)
      .def_readwrite("min_area_px", &DetectionOptions::min_area_px)
      .def_readwrite("psf_fwhm_px", &DetectionOptions::psf_fwhm_px)
      .def_readwrite("deblend_sigma", &DetectionOptions::deblend_sigma)
      .def_readwrite("deblend_contrast", &DetectionOptions::deblend_contrast)
      .def_readwrite("centroid", &DetectionOptions::centroid)
      .def_readwrite("fit_min_snr", &DetectionOptions::fit_min_snr)
      .def_readwrite("saturation_adu", &DetectionOptions::saturation_adu)
      .def_readwrite("gain_e_per_adu", &DetectionOptions::gain_e_per_adu)
      .def_readwrite("sharpness_fraction", &DetectionOptions::sharpness_fraction)
      .def_readwrite("keep_rejected", &DetectionOptions::keep_rejected)
      .def_readwrite("max_fwhm_ratio", &DetectionOptions::max_fwhm_ratio)
      .def_readwrite("background_mesh_px", &DetectionOptions::background_mesh_px)
      .def_readwrite("max_stars", &DetectionOptions::max_stars)
      .def_readwrite("num_threads", &DetectionOptions::num_threads)
      .def("check", &DetectionOptions::Check);

  py::class_<DetectionSummary>(m, "DetectionSummary")
      .def_readonly("width", &DetectionSummary::width)
      .def_readonly("height", &DetectionSummary::height)
      .def_readonly("background_adu", &DetectionSummary::background_adu)
      .def_readonly("noise_adu", &DetectionSummary::noise_adu)
      .def_readonly("psf_fwhm_px", &DetectionSummary::psf_fwhm_px)
      .def_readonly("psf_fwhm_estimated", &DetectionSummary::psf_fwhm_estimated)
      .def_readonly("saturation_adu", &DetectionSummary::saturation_adu)
      .def_readonly("filter_noise_scale", &DetectionSummary::filter_noise_scale)
      .def_readonly("regions", &DetectionSummary::regions)
      .def_readonly("candidates", &DetectionSummary::candidates)
      .def_readonly("stars", &DetectionSummary::stars)
      .def_readonly("rejected_small", &DetectionSummary::rejected_small)
      .def_readonly("rejected_sharp", &DetectionSummary::rejected_sharp)
      .def_readonly("rejected_extended", &DetectionSummary::rejected_extended)
      .def_readonly("blended", &DetectionSummary::blended)
      .def_readonly("saturated", &DetectionSummary::saturated)
      .def_readonly("threads", &DetectionSummary::threads)
      .def_readonly("time_background_ms", &DetectionSummary::time_background_ms)
      .def_readonly("time_filter_ms", &DetectionSummary::time_filter_ms)
      .def_readonly("time_segment_ms", &DetectionSummary::time_segment_ms)
      .def_readonly("time_measure_ms", &DetectionSummary::time_measure_ms)
      .def_readonly("time_total_ms", &DetectionSummary::time_total_ms)
      .def_readonly("message", &DetectionSummary::message)
      .def_readonly("candidates_dropped", &DetectionSummary::candidates_dropped)
      .def("brief_report", &DetectionSummary::BriefReport)
      .def(py::pickle([](const DetectionSummary& s) { return SummaryState(s); },
                      [](const py::dict& d) { return SummaryFromState(d); }))
      .def("__repr__", [](const DetectionSummary& s) { return "<DetectionSummary " + s.BriefReport() + ">"; });

  // The star columns: built once per result on first access and kept (read-only numpy arrays)
  // in the instance __dict__, so `r.u_px` is the same array every time, not a copy per access.
  // Pickling (Dask ships results between processes) writes the summary and the columns and
  // rebuilds the C++ stars from them; the JSON of detect_json.h has no reader, hence this state.
  using R = DetectionResult;
  py::class_<R, std::shared_ptr<R>> result_class(
      m, "DetectionResult",
      "The stars detected in one image (made by skyreg.detect): one read-only numpy column per "
      "measured quantity, sorted by flux, brightest first, and the summary; len() is the "
      "number of stars.",
      py::dynamic_attr());
  result_class
      .def_readonly("summary", &R::summary,
                    "The detection's summary: background, noise, PSF width, counts, timings, "
                    "message (a DetectionSummary).")
      .def("__len__", [](const R& r) { return r.stars.size(); })
      .def("__repr__", [](const R& r) { return "<DetectionResult " + r.summary.BriefReport() + ">"; })
      .def(py::pickle(
          [](const py::object& self) {
            const R& r = self.cast<const R&>();
            py::dict columns;
            for (const StarColumnField& f : kStarColumns) columns[f.name] = f.column(r.stars);
            return py::make_tuple(SummaryState(r.summary), columns);
          },
          [](const py::tuple& state) {
            SKYREG_REQUIRE(state.size() == 2, "DetectionResult pickle: expected (summary, columns)");
            auto r = std::make_shared<R>();
            r->summary = SummaryFromState(state[0].cast<py::dict>());
            const py::dict columns = state[1].cast<py::dict>();
            for (const StarColumnField& f : kStarColumns) f.restore(columns[f.name], r->stars);
            return std::make_pair(r, py::dict());
          }));
  for (const StarColumnField& field : kStarColumns) {
    const StarColumnField* f = &field;
    result_class.def_property_readonly(f->name, [f](const py::object& self) -> py::object {
      py::dict cache = self.attr("__dict__");
      const py::str key(std::string("_column_") + f->name);
      if (cache.contains(key)) return cache[key];
      py::array column = f->column(self.cast<const R&>().stars);
      column.attr("flags").attr("writeable") = false;
      cache[key] = column;
      return column;
    }, f->doc);
  }
  m.attr("FLAG_SATURATED") = static_cast<uint32_t>(kDetectSaturated);
  m.attr("FLAG_BLENDED") = static_cast<uint32_t>(kDetectBlended);
  m.attr("FLAG_EDGE") = static_cast<uint32_t>(kDetectEdge);
  m.attr("FLAG_TOO_SHARP") = static_cast<uint32_t>(kDetectTooSharp);
  m.attr("FLAG_FIT_FAILED") = static_cast<uint32_t>(kDetectFitFailed);
  m.attr("FLAG_EXTENDED") = static_cast<uint32_t>(kDetectExtended);

  m.def(
      "detect",
      [](const py::object& source, const DetectionOptions& options, int hdu) {
        options.Check();
        Image image = ImageFromObject(source, hdu);
        CheckSignals();
        auto result = std::make_shared<DetectionResult>();
        {
          py::gil_scoped_release release;
          *result = DetectStars(image, options);
        }
        CheckSignals();
        return result;
      },
      py::arg("image"), py::arg("options"), py::arg("hdu") = 0,
      "Detects stars in an image (numpy array or path); see detect/detect.h.");

  m.def(
      "image_from_array",
      [](const py::array& array) { return ArrayFromImage(ImageFromArray(array)); },
      py::arg("array"),
      "The float32 luminance image skyreg makes of an array (for checks).\n\n"
      "Parameters\n----------\narray : numpy.ndarray\n"
      "    2-D or colour 3-D image of any supported dtype (docs/python.md).\n\n"
      "Returns\n-------\nnumpy.ndarray\n    float32 (rows, columns): what skyreg detects on.\n\n"
      "Raises\n------\nInputError\n    On an unsupported dtype, shape or size.\n");
  m.def(
      "read_image",
      [](const std::string& path, int hdu) {
        ReadImageOptions options;
        options.hdu = hdu;
        Image image;
        {
          py::gil_scoped_release release;
          image = ReadImage(path, options);
        }
        return ArrayFromImage(image);
      },
      py::arg("path"), py::arg("hdu") = 0,
      "Reads an image file as skyreg does.\n\n"
      "Parameters\n----------\npath : str\n    FITS, TIFF, PNG, JPEG or camera raw file.\n"
      "hdu : int, optional\n    The FITS HDU (0: the first with an image).\n\n"
      "Returns\n-------\nnumpy.ndarray\n    float32 (rows, columns) luminance.\n\n"
      "Raises\n------\nInputError\n    When the file cannot be read as an image.\n");
}

void BindCatalog(py::module_& m) {
  py::class_<Catalog, std::shared_ptr<Catalog>>(m, "Catalog")
      .def(py::init([](const std::string& path, const std::string& format, bool cache) {
             std::shared_ptr<Catalog> catalog;
             py::gil_scoped_release release;
             if (path.empty()) {
               catalog = std::make_shared<Catalog>(LoadDefaultCatalog());
             } else {
               const CatalogFormat f = ParseCatalogFormat(format);
               catalog = std::make_shared<Catalog>(cache ? LoadCatalogCached(path, f)
                                                         : LoadCatalog(path, f));
             }
             return catalog;
           }),
           py::arg("path") = "", py::arg("format") = "auto", py::arg("cache") = true,
           "Loads a star catalogue (default: KStars stars.dat through the binary cache).")
      .def("__len__", &Catalog::size)
      .def_property_readonly("info", [](const Catalog& c) {
        const CatalogInfo i = c.Info();
        py::dict d;
        d["path"] = i.path;
        d["format"] = std::string(CatalogFormatName(i.format));
        d["source"] = i.source;
        d["mag_band"] = i.mag_band;
        d["star_count"] = i.star_count;
        d["mag_min"] = i.mag_min;
        d["mag_max"] = i.mag_max;
        d["epoch_min_jyear"] = i.epoch_min_jyear;
        d["epoch_max_jyear"] = i.epoch_max_jyear;
        d["with_proper_motion"] = i.with_proper_motion;
        d["with_parallax"] = i.with_parallax;
        d["cache_status"] = i.cache_status;
        d["load_ms"] = i.load_ms;
        d["report"] = i.BriefReport();
        return d;
      })
      .def(
          "cone",
          [](const Catalog& c, double ra_deg, double dec_deg, double radius_deg, double mag_max) {
            const std::vector<uint32_t> idx =
                c.Cone(ra_deg * kDegToRad, dec_deg * kDegToRad, radius_deg * kDegToRad, mag_max);
            return py::array_t<uint32_t>(static_cast<py::ssize_t>(idx.size()), idx.data());
          },
          py::arg("ra_deg"), py::arg("dec_deg"), py::arg("radius_deg"),
          py::arg("mag_max") = std::numeric_limits<double>::infinity(),
          "Indices of the stars within radius_deg of (ra_deg, dec_deg), brightest first.")
      .def(
          "columns",
          [](const Catalog& c, py::object indices) {
            std::vector<uint32_t> idx;
            if (indices.is_none()) {
              idx.resize(c.size());
              for (size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<uint32_t>(i);
            } else {
              auto a = py::array_t<int64_t, py::array::forcecast>::ensure(indices);
              SKYREG_REQUIRE(a && a.ndim() == 1, "indices: expected a 1-D integer array");
              for (py::ssize_t i = 0; i < a.shape(0); ++i) {
                const int64_t k = a.at(i);
                SKYREG_REQUIRE(k >= 0 && static_cast<size_t>(k) < c.size(),
                               "indices: " << k << " is outside the catalogue (" << c.size() << " stars)");
                idx.push_back(static_cast<uint32_t>(k));
              }
            }
            const py::ssize_t n = static_cast<py::ssize_t>(idx.size());
            py::array_t<double> ra(n), dec(n), mag(n), pmra(n), pmdec(n), plx(n), epoch(n);
            py::list ids, names;
            for (py::ssize_t i = 0; i < n; ++i) {
              const Star& s = c[idx[i]];
              ra.mutable_at(i) = s.ra_rad * kRadToDeg;
              dec.mutable_at(i) = s.dec_rad * kRadToDeg;
              mag.mutable_at(i) = s.mag;
              pmra.mutable_at(i) = s.pmra_masyr;
              pmdec.mutable_at(i) = s.pmdec_masyr;
              plx.mutable_at(i) = s.parallax_mas;
              epoch.mutable_at(i) = s.epoch_jyear;
              ids.append(s.id);
              names.append(s.name);
            }
            py::dict d;
            d["ra_deg"] = ra;
            d["dec_deg"] = dec;
            d["mag"] = mag;
            d["pmra_masyr"] = pmra;
            d["pmdec_masyr"] = pmdec;
            d["parallax_mas"] = plx;
            d["epoch_jyear"] = epoch;
            d["id"] = ids;
            d["name"] = names;
            return d;
          },
          py::arg("indices") = py::none(), "Star columns (numpy arrays; id/name lists).");
}

void BindSky(py::module_& m) {
  m.def(
      "altaz",
      [](py::array_t<double, py::array::forcecast> ra_deg, py::array_t<double, py::array::forcecast> dec_deg,
         const std::vector<double>& site, const std::string& time, double pressure_hpa,
         double temperature_c, double humidity, double wavelength_um, double dut1_s,
         double epoch_jyear, double pmra_masyr, double pmdec_masyr, double parallax_mas) {
        const ObservedFrame frame =
            MakeFrame(site, time, pressure_hpa, temperature_c, humidity, wavelength_um, dut1_s);
        SKYREG_REQUIRE(ra_deg.size() == dec_deg.size(),
                       "altaz: ra_deg and dec_deg differ in length (" << ra_deg.size() << " vs "
                                                                     << dec_deg.size() << ")");
        const py::ssize_t n = ra_deg.size();
        py::array_t<double> az(n), el(n);
        const double* ra = ra_deg.data();
        const double* dec = dec_deg.data();
        for (py::ssize_t i = 0; i < n; ++i) {
          SKYREG_REQUIRE(dec[i] >= -90 && dec[i] <= 90,
                         "altaz: dec_deg must be within [-90, 90], got " << dec[i]);
          Star star;
          star.ra_rad = ra[i] * kDegToRad;
          star.dec_rad = dec[i] * kDegToRad;
          star.epoch_jyear = epoch_jyear;
          star.pmra_masyr = pmra_masyr;
          star.pmdec_masyr = pmdec_masyr;
          star.parallax_mas = parallax_mas;
          const AzEl a = frame.IcrsToObserved(star);
          az.mutable_at(i) = a.az_rad * kRadToDeg;
          el.mutable_at(i) = a.el_rad * kRadToDeg;
        }
        return py::make_tuple(az, el);
      },
      py::arg("ra_deg"), py::arg("dec_deg"), py::arg("site"), py::arg("time"),
      py::arg("pressure_hpa") = 0.0, py::arg("temperature_c") = 10.0, py::arg("humidity") = 0.5,
      py::arg("wavelength_um") = 0.55, py::arg("dut1_s") = 0.0, py::arg("epoch_jyear") = 2000.0,
      py::arg("pmra_masyr") = 0.0, py::arg("pmdec_masyr") = 0.0, py::arg("parallax_mas") = 0.0);
  m.def(
      "radec",
      [](py::array_t<double, py::array::forcecast> az_deg, py::array_t<double, py::array::forcecast> el_deg,
         const std::vector<double>& site, const std::string& time, double pressure_hpa,
         double temperature_c, double humidity, double wavelength_um, double dut1_s) {
        const ObservedFrame frame =
            MakeFrame(site, time, pressure_hpa, temperature_c, humidity, wavelength_um, dut1_s);
        SKYREG_REQUIRE(az_deg.size() == el_deg.size(),
                       "radec: az_deg and el_deg differ in length (" << az_deg.size() << " vs "
                                                                    << el_deg.size() << ")");
        const py::ssize_t n = az_deg.size();
        py::array_t<double> ra(n), dec(n);
        for (py::ssize_t i = 0; i < n; ++i) {
          const double el = el_deg.data()[i];
          SKYREG_REQUIRE(el >= -90 && el <= 90, "radec: el_deg must be within [-90, 90], got " << el);
          const RaDec r = frame.ObservedToIcrs(az_deg.data()[i] * kDegToRad, el * kDegToRad);
          ra.mutable_at(i) = r.ra_rad * kRadToDeg;
          dec.mutable_at(i) = r.dec_rad * kRadToDeg;
        }
        return py::make_tuple(ra, dec);
      },
      py::arg("az_deg"), py::arg("el_deg"), py::arg("site"), py::arg("time"),
      py::arg("pressure_hpa") = 0.0, py::arg("temperature_c") = 10.0, py::arg("humidity") = 0.5,
      py::arg("wavelength_um") = 0.55, py::arg("dut1_s") = 0.0);
}

}  // namespace
}  // namespace skyreg::python

PYBIND11_MODULE(_skyreg, m) {
  using namespace skyreg::python;
  m.doc() = "skyreg's C++ library (internal: use the skyreg package; docs/python.md)";
  m.attr("__version__") = SKYREG_VERSION;  // skyreg/version.h, from CMakeLists.txt's project()
  static py::exception<skyreg::Error> error(m, "Error", PyExc_RuntimeError);
  // InputError is both a skyreg.Error and a ValueError: a class of two bases, which
  // py::exception cannot make. Owned by the module attribute for the interpreter's life.
  const py::tuple input_error_bases = py::make_tuple(error, py::handle(PyExc_ValueError));
  static PyObject* input_error = PyErr_NewExceptionWithDoc(
      "skyreg.InputError",
      "Bad input (a file, key, field or value), with the library's message naming it; a "
      "skyreg.Error and a ValueError.",
      input_error_bases.ptr(), nullptr);
  if (input_error == nullptr) throw py::error_already_set();
  m.attr("InputError") = py::handle(input_error);
  static py::exception<skyreg::InternalError> internal_error(m, "InternalError", error.ptr());
  error.attr("__doc__") =
      "Any error skyreg raises (a RuntimeError); InputError and InternalError are kinds of it.";
  internal_error.attr("__doc__") =
      "A bug in skyreg (a check of the library's own invariants failed): please report it.";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const skyreg::InputError& e) {
      PyErr_SetString(input_error, e.what());
    } catch (const skyreg::InternalError& e) {
      internal_error(e.what());
    } catch (const skyreg::Error& e) {
      error(e.what());
    }
  });
  BindDetection(m);
  BindCatalog(m);
  BindSky(m);
  BindSolve(m);
  BindNight(m);
}
