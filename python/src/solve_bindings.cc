// python/src/solve_bindings.cc: solve, register, stack and batch-frame bindings of skyreg._skyreg.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Python.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "skyreg/batch/batch.h"
#include "skyreg/calibrate/wcs.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/centroid_list.h"
#include "skyreg/image/image_io.h"
#include "skyreg/register/register.h"
#include "skyreg/register/register_io.h"
#include "skyreg/register/stack.h"
#include "skyreg/register/stack_rig.h"
#include "skyreg/rig/rig.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve.h"
#include "skyreg/solve/solve_file.h"
#include "skyreg/solve/solve_json.h"
#include "skyreg/solve/solve_options_table.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/output_file.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"
#include "skyreg_bindings.h"

namespace py = pybind11;

namespace skyreg::python {
namespace {

// The caller's hints: the keys of skyreg.solve(hints=...) (solve/hints.h HintsFromJson, docs/python.md),
// the same meaning and units as the `skyreg solve` options of the same names.
SolveHints HintsFromDict(const py::dict& d) { return HintsFromJson(PythonToJson(d), "hints"); }

// A rig given as a path (str or os.PathLike: ReadRigFile) or as a dict (rig/rig.h ParseRig;
// image paths relative to the current folder).
Rig RigFromPython(const py::object& rig_source) {
  if (py::isinstance<py::dict>(rig_source)) return ParseRig(PythonToJson(rig_source), "<rig dict>");
  const std::string path = py::str(py::module_::import("os").attr("fspath")(rig_source));
  return ReadRigFile(path);
}

// skyreg.stack's summary (register/stack_rig.h StackRigResult; docs/python.md).
py::dict StackSummary(const Rig& rig, const StackRigResult& r, const StackRigOptions& options,
                      const std::string& stack_path, const std::string& weight_path) {
  py::dict d;
  d["stacked"] = r.stacked;
  d["reason"] = r.reason;
  d["nothing_registered"] = r.nothing_registered;
  d["reference_camera"] = r.reference_camera;
  d["exposure"] = rig.exposures[r.exposure_index].name;
  d["method"] = StackMethodName(options.stack.method);
  d["resample"] = ResampleKernelName(options.stack.kernel);
  py::list left_out;
  for (const StackLeftOut& s : r.left_out) {
    py::dict c;
    c["camera"] = s.camera;
    c["reason"] = s.reason;
    left_out.append(c);
  }
  d["left_out"] = left_out;
  py::list inputs;
  for (const StackInputSummary& s : r.stack.inputs) {
    py::dict c;
    c["camera"] = s.name;
    c["background_adu"] = s.background_adu;
    c["noise_adu"] = s.noise_adu;
    c["coverage_fraction"] = s.coverage_fraction;
    c["mean_flux_scale"] = s.mean_flux_scale;
    inputs.append(c);
  }
  d["inputs"] = inputs;
  d["stack_path"] = r.stacked ? py::object(py::str(stack_path)) : py::object(py::none());
  d["weight_path"] = r.stacked ? py::object(py::str(weight_path)) : py::object(py::none());
  d["stack_noise_adu"] = r.stack_noise_adu;
  d["register_ms"] = r.register_ms;
  d["stack_ms"] = r.stack_ms;
  return d;
}

// The identified stars of a solve as columns (numpy arrays; id and name lists).

py::dict StarColumns(const SolveResult& r) {
  const py::ssize_t n = static_cast<py::ssize_t>(r.stars.size());
  py::array_t<double> mu(n), mv(n), pu(n), pv(n), res(n), mag(n);
  py::array_t<int32_t> det(n);
  py::array_t<uint32_t> cat(n), flags(n);
  py::array_t<bool> outlier(n);
  py::list ids, names;
  for (py::ssize_t i = 0; i < n; ++i) {
    const SolvedStar& s = r.stars[i];
    mu.mutable_at(i) = s.measured_uv_px.x();
    mv.mutable_at(i) = s.measured_uv_px.y();
    pu.mutable_at(i) = s.predicted_uv_px.x();
    pv.mutable_at(i) = s.predicted_uv_px.y();
    res.mutable_at(i) = s.residual_px;
    mag.mutable_at(i) = s.mag;
    det.mutable_at(i) = s.detection_index;
    cat.mutable_at(i) = s.catalog_index;
    flags.mutable_at(i) = s.detection_flags;
    outlier.mutable_at(i) = s.outlier;
    ids.append(s.id);
    names.append(s.name);
  }
  py::dict d;
  d["measured_u_px"] = mu;
  d["measured_v_px"] = mv;
  d["predicted_u_px"] = pu;
  d["predicted_v_px"] = pv;
  d["residual_px"] = res;
  d["mag"] = mag;
  d["detection_index"] = det;
  d["catalog_index"] = cat;
  d["detection_flags"] = flags;
  d["outlier"] = outlier;
  d["id"] = ids;
  d["name"] = names;
  return d;
}


nlohmann::json FrameToJson(const BatchFrame& f) {
  return {{"image", f.image}, {"camera", f.camera}, {"hints", f.hints}, {"index", f.index},
          {"chain", f.chain}, {"seed_from", f.seed_from}, {"rig", f.rig}, {"night_attitude", f.night_attitude}};
}

BatchFrame FrameFromJson(const nlohmann::json& j) {
  SKYREG_REQUIRE(j.is_object() && j.contains("image") && j["image"].is_string(),
                 "batch frame: expected a dict with \"image\", got " << JsonExcerpt(j));
  BatchFrame f;
  f.image = j["image"].get<std::string>();
  f.camera = j.value("camera", std::string());
  f.hints = j.value("hints", nlohmann::json::object());
  f.index = j.value("index", 0);
  f.chain = j.value("chain", -1);
  f.seed_from = j.value("seed_from", -1);
  f.rig = j.value("rig", false);
  f.night_attitude = j.value("night_attitude", std::string());
  return f;
}

py::object FramesToPython(const std::vector<BatchFrame>& frames) {
  nlohmann::json a = nlohmann::json::array();
  for (const BatchFrame& f : frames) a.push_back(FrameToJson(f));
  return JsonToPython(a);
}

std::vector<BatchFrame> FramesFromPython(const py::object& frames) {
  const nlohmann::json a = PythonToJson(frames);
  SKYREG_REQUIRE(a.is_array(), "batch frames: expected a list of frame dicts");
  std::vector<BatchFrame> out;
  for (const nlohmann::json& j : a) out.push_back(FrameFromJson(j));
  return out;
}

// The C++ batch (RunBatch, batch/batch.h: its chains, seeding, jobs and threads) driven from
// Python. RunBatch runs on a thread of its own while the calling thread waits with the GIL
// released; each new line is handed to `on_line` (Python, on the calling thread) as it is
// written, and Ctrl-C is polled there, because only Python's main thread sees signals: a
// KeyboardInterrupt (or an exception from `on_line`) sets RunBatch's stop flag, the frames
// running finish (and are written), then it is raised. Returns the lines of this run (text).
py::list RunBatchFromPython(const py::object& frames_in, const py::object& done_in,
                            const BatchOptions& options, const Catalog& catalog,
                            const std::shared_ptr<ResultsWriter>& writer,
                            const py::object& on_line) {
  options.Check();
  const std::vector<BatchFrame> frames = FramesFromPython(frames_in);
  std::map<std::string, nlohmann::json> done;
  if (!done_in.is_none()) {
    const nlohmann::json d = PythonToJson(done_in);
    SKYREG_REQUIRE(d.is_object(), "batch done lines: expected a dict {image: line}");
    for (const auto& [image, line] : d.items()) done.emplace(image, line);
  }
  std::mutex mutex;
  std::condition_variable wake;
  std::deque<std::string> fresh;  // lines written, not yet handed to Python
  bool finished = false;
  std::exception_ptr error;
  std::atomic<bool> stop{false};
  const BatchLineSink append = [&](const nlohmann::json& line) {
    if (writer) writer->Append(line);
    std::string text = line.dump();
    {
      std::lock_guard<std::mutex> lock(mutex);
      fresh.push_back(std::move(text));
    }
    wake.notify_one();
  };
  std::thread runner([&] {
    try {
      RunBatch(frames, done, options, catalog, append, stop);
    } catch (...) {
      error = std::current_exception();
    }
    {
      std::lock_guard<std::mutex> lock(mutex);
      finished = true;
    }
    wake.notify_one();
  });
  // Whatever leaves this function (a return, KeyboardInterrupt, an error) stops and joins the
  // runner first: it holds references to this frame.
  struct Joiner {
    std::thread& runner;
    std::atomic<bool>& stop;
    ~Joiner() {
      stop = true;
      py::gil_scoped_release release;
      if (runner.joinable()) runner.join();
    }
  } joiner{runner, stop};
  py::list lines;
  for (bool end = false; !end;) {
    std::deque<std::string> ready;
    {
      py::gil_scoped_release release;
      std::unique_lock<std::mutex> lock(mutex);
      wake.wait_for(lock, std::chrono::milliseconds(100), [&] { return finished || !fresh.empty(); });
      ready.swap(fresh);
      end = finished;
    }
    for (std::string& text : ready) {
      py::str line(text);
      lines.append(line);
      if (!on_line.is_none()) on_line(line);
    }
    if (!end && PyErr_CheckSignals() != 0) throw py::error_already_set();
  }
  if (error) std::rethrow_exception(error);
  return lines;
}


const char* KindName(OptionKind kind) {
  switch (kind) {
    case OptionKind::kNumber: return "number";
    case OptionKind::kInteger: return "integer";
    case OptionKind::kFlags: return "flags";
    case OptionKind::kBool: return "bool";
    case OptionKind::kChoice: return "choice";
  }
  return "number";
}

// A table value as Python: float (None for an unset limit), int, bool or the choice's name.
py::object OptionToPython(const SolveOptionField& f, double v) {
  switch (f.kind) {
    case OptionKind::kBool: return py::bool_(v != 0);
    case OptionKind::kInteger:
    case OptionKind::kFlags: return py::int_(static_cast<long long>(v));
    case OptionKind::kChoice: return py::str(Split(f.choices, '|').at(static_cast<size_t>(v)));
    case OptionKind::kNumber: break;
  }
  if (f.infinity_is_unset && std::isinf(v)) return py::none();
  return py::float_(v);
}

// A Python value for a table row, as strictly as the CLI: a bool only for booleans, an int
// (not a bool, not a float) for integers, a real number (not a bool) for numbers, a str for
// choices; then the row's range. InputError names the keyword and the accepted range.
double OptionFromPython(const SolveOptionField& f, const py::object& v) {
  const std::string where = std::string("solve option ") + f.name;
  const bool is_bool = py::isinstance<py::bool_>(v);
  auto refuse = [&]() -> double {
    throw InputError(where + ": must be " + OptionRangeText(f) + (*f.unit ? " " : "") + f.unit +
                     (f.infinity_is_unset ? " or None" : "") + ", got " +
                     std::string(py::repr(v)).substr(0, 60));
  };
  double value = 0;
  switch (f.kind) {
    case OptionKind::kBool:
      if (!is_bool) return refuse();
      value = v.cast<bool>() ? 1 : 0;
      break;
    case OptionKind::kChoice: {
      if (!py::isinstance<py::str>(v)) return refuse();
      const std::vector<std::string> c = Split(f.choices, '|');
      const auto it = std::find(c.begin(), c.end(), v.cast<std::string>());
      if (it == c.end()) return refuse();
      value = static_cast<double>(it - c.begin());
      break;
    }
    case OptionKind::kInteger:
    case OptionKind::kFlags: {
      if (is_bool || py::isinstance<py::float_>(v) || !py::hasattr(v, "__index__")) return refuse();
      int overflow = 0;
      const py::int_ i(v.attr("__index__")());
      const long long n = PyLong_AsLongLongAndOverflow(i.ptr(), &overflow);
      if (overflow != 0) return refuse();
      value = static_cast<double>(n);
      break;
    }
    case OptionKind::kNumber:
      if (v.is_none() && f.infinity_is_unset) return std::numeric_limits<double>::infinity();
      if (is_bool || py::isinstance<py::str>(v) || !py::hasattr(v, "__float__")) return refuse();
      try {
        value = py::float_(v).cast<double>();
      } catch (const py::error_already_set&) {
        return refuse();  // an int too large for a double
      }
      if (!std::isfinite(value)) return refuse();
      break;
  }
  CheckOptionValue(f, value, where);
  return value;
}

// What skyreg.solve and skyreg.solve_centroids return: {document, wcs_cards, stars, field}.
py::dict FileResultDict(const SolveFileResult& file) {
  py::dict d;
  d["document"] = JsonToPython(file.document);
  d["wcs_cards"] = file.has_wcs ? file.wcs.HeaderCards() : std::vector<std::string>{};
  d["stars"] = StarColumns(file.result);
  d["field"] = file.has_wcs ? py::object(FieldOfWcs(file.wcs.HeaderCards(), file.wcs.width, file.wcs.height))
                            : py::object(py::none());
  return d;
}

}  // namespace

void BindSolve(py::module_& m) {
  py::enum_<SolveMode>(m, "SolveMode")
      .value("auto", SolveMode::kAuto)
      .value("hinted", SolveMode::kHinted)
      .value("blind", SolveMode::kBlind);
  // One property per row of the options table (solve/solve_options_table.h), each set through
  // the table's strict check; `detection` is the nested DetectionOptions.
  py::class_<SolveOptions> options_class(m, "SolveOptions");
  options_class.def(py::init<>())
      .def_readwrite("detection", &SolveOptions::detection)
      .def("check", &SolveOptions::Check)
      .def("to_dict", [](const SolveOptions& o) { return JsonToPython(SolveOptionsToJson(o)); },
           "The options as SolveOptionsToJson writes them (the table's JSON keys).")
      .def_static("from_dict",
                  [](const py::object& d) { return SolveOptionsFromJson(PythonToJson(d), "solve options"); },
                  "SolveOptionsFromJson: unknown keys and out-of-range values raise InputError.");
  static std::deque<std::string> docs;  // pybind11 keeps the property doc's pointer
  for (const SolveOptionField& field : SolveOptionTable()) {
    const SolveOptionField* f = &field;
    docs.push_back(OptionHelpText(*f));
    options_class.def_property(
        f->name, py::cpp_function([f](const SolveOptions& o) { return OptionToPython(*f, f->get(o)); }),
        py::cpp_function([f](SolveOptions& o, const py::object& v) { f->set(o, OptionFromPython(*f, v)); }),
        docs.back().c_str());
  }
  m.def(
      "installed_deeper_catalogs",
      []() {
        std::vector<std::string> paths;
        for (const std::filesystem::path& p : InstalledDeeperCatalogs()) paths.push_back(p.string());
        return paths;
      },
      "The deeper catalogues installed on this machine, deepest first (solve/catalog_depth.h: "
      "Debian's astrometry-data-tycho2 index files, then Stellarium's stars).");
  m.def("solve_option_table", []() {
    py::list rows;
    for (const SolveOptionField& f : SolveOptionTable()) {
      py::dict row;
      row["name"] = f.name;
      row["cli_flag"] = f.cli_flag;
      row["kind"] = KindName(f.kind);
      row["lo"] = f.lo;
      row["hi"] = f.hi;
      row["range"] = OptionRangeText(f);
      row["unit"] = f.unit;
      row["choices"] = f.kind == OptionKind::kChoice ? py::cast(Split(f.choices, '|')) : py::none();
      row["default"] = OptionToPython(f, f.get(SolveOptions{}));
      row["doc"] = f.doc;
      row["help"] = OptionHelpText(f);
      rows.append(row);
    }
    return rows;
  }, "The solve options table (solve/solve_options_table.h): one dict per option.");

  m.def(
      "solve",
      [](const py::object& source, const py::dict& hints_dict, const SolveOptions& solve_options,
         bool blind, int hdu, const Catalog& catalog, bool want_wcs,
         const std::vector<std::string>& deeper_catalogs, const py::object& mask) {
        SolveFileOptions options;
        options.solve = solve_options;
        if (blind) options.solve.mode = SolveMode::kBlind;
        options.hdu = hdu;
        options.deeper_catalogs.assign(deeper_catalogs.begin(), deeper_catalogs.end());
        options.always_fit_wcs = want_wcs;
        options.Check();
        // The sky mask (detect/sky_mask.h): a path, or an array of the image's size.
        if (!mask.is_none()) {
          if (py::isinstance<py::str>(mask) || py::hasattr(mask, "__fspath__")) {
            options.sky_mask = std::make_shared<const SkyMask>(
                ReadSkyMask(std::string(py::str(py::module_::import("os").attr("fspath")(mask)))));
          } else {
            options.sky_mask = std::make_shared<const SkyMask>(SkyMaskFromImage(ImageFromObject(mask, 0), "<array>"));
          }
        }
        const SolveHints hints = HintsFromDict(hints_dict);
        const bool is_path = py::isinstance<py::str>(source) || py::hasattr(source, "__fspath__");
        SolveFileResult file;
        if (is_path) {
          const std::string path = py::str(py::module_::import("os").attr("fspath")(source));
          py::gil_scoped_release release;
          file = SolveFile(path, hints, catalog, options);
        } else {
          const Image image = ImageFromObject(source, hdu);
          CheckSignals();
          py::gil_scoped_release release;
          file = SolveLoadedImage(image, "<array>", hints, catalog, options);
        }
        CheckSignals();
        return FileResultDict(file);
      },
      py::arg("image"), py::arg("hints"), py::arg("options"), py::arg("blind"), py::arg("hdu"),
      py::arg("catalog"), py::arg("wcs"), py::arg("deeper_catalogs"), py::arg("mask") = py::none(),
      "Solves one image (solve/solve_file.h): hints from the FITS header (for a FITS path) and "
      "the caller (the caller wins), the deeper catalogues of a narrow field "
      "(SolveFileOptions::deeper_catalogs), the sky mask (a path or an array; None = none); "
      "returns {document, wcs_cards, stars}.");

  m.def(
      "solve_centroids",
      [](const std::vector<double>& u_px, const std::vector<double>& v_px, const std::vector<double>& flux,
         int width, int height, const py::dict& hints_dict, const SolveOptions& solve_options, bool blind,
         const Catalog& catalog, bool want_wcs, const std::vector<std::string>& deeper_catalogs) {
        SolveFileOptions options;
        options.solve = solve_options;
        if (blind) options.solve.mode = SolveMode::kBlind;
        options.deeper_catalogs.assign(deeper_catalogs.begin(), deeper_catalogs.end());
        options.always_fit_wcs = want_wcs;
        options.Check();
        const SolveHints hints = HintsFromDict(hints_dict);
        CentroidList list;
        list.u_px = u_px;
        list.v_px = v_px;
        list.flux = flux;
        list.width = width;
        list.height = height;
        const DetectionResult stars = DetectionFromCentroids(list, "centroids");
        SolveFileResult file;
        {
          py::gil_scoped_release release;
          file = SolveStarList(stars, "<centroids>", hints, catalog, options);
        }
        CheckSignals();
        return FileResultDict(file);
      },
      py::arg("u_px"), py::arg("v_px"), py::arg("flux"), py::arg("width"), py::arg("height"),
      py::arg("hints"), py::arg("options"), py::arg("blind"), py::arg("catalog"), py::arg("wcs"),
      py::arg("deeper_catalogs"),
      "Solves a star list given as centroids (detect/centroid_list.h, solve/solve_file.h "
      "SolveStarList); returns {document, wcs_cards, stars, field}.");

  m.def(
      "register",
      [](const py::object& rig_source, const Catalog& catalog, double pointing_tol_deg,
         double seeded_tol_deg, bool seed, bool joint, const std::string& reference,
         int num_threads) {
        // The options first: a bad value is refused before the rig and its images are read.
        RegisterOptions options;
        options.solve.pointing_tolerance_deg = pointing_tol_deg;
        options.seeded_pointing_tolerance_deg = seeded_tol_deg;
        options.seed = seed;
        options.joint = joint;
        options.reference_camera = reference;
        options.num_threads = num_threads;
        options.Check();
        const Rig rig = RigFromPython(rig_source);
        nlohmann::json document;
        {
          py::gil_scoped_release release;
          const std::vector<Image> images = ReadRigImages(rig);
          {
            CheckSignals();
          }
          const RegistrationResult result = RegisterImages(rig, images, catalog, options);
          document = RegistrationToJson(result, rig);
        }
        CheckSignals();
        return JsonToPython(document);
      },
      py::arg("rig"), py::arg("catalog"), py::arg("pointing_tolerance_deg") = 1.0,
      py::arg("seeded_pointing_tolerance_deg") = 0.5, py::arg("seed") = true,
      py::arg("joint") = true, py::arg("reference_camera") = "", py::arg("num_threads") = 2,
      "Registers every camera of a rig (path or dict); returns the registration.json document.");

  m.def(
      "stack",
      [](const py::object& rig_source, const std::string& out, const std::string& registration,
         const Catalog* catalog, const std::string& reference, const std::string& exposure,
         const std::string& method, const std::string& resample, double clip_sigma,
         bool subtract_background, int num_threads) {
        // The options and the output paths first: refused before the rig and its images are read.
        StackRigOptions options;
        options.stack.method = ParseStackMethod(method);
        options.stack.kernel = ParseResampleKernel(resample);
        options.stack.clip_sigma = clip_sigma;
        options.stack.subtract_background = subtract_background;
        options.stack.num_threads = num_threads;
        options.register_options.num_threads = num_threads;
        options.reference_camera = reference;
        options.exposure = exposure;
        options.registration_path = registration;
        options.Check();
        CheckOutputPath(out, "out");
        const std::string weight_path = StackWeightPath(out).string();
        CheckOutputPath(weight_path, "out's weight map");
        const Rig rig = RigFromPython(rig_source);
        FileRoles roles;  // this call's own (util/output_file.h): no input is overwritten
        AddStackFileRoles(rig, options, out, "out", roles);
        StackRigResult result;
        {
          py::gil_scoped_release release;
          result = StackRig(rig, options, catalog);
          if (result.stacked) WriteStackFits(result, out);
        }
        CheckSignals();
        return StackSummary(rig, result, options, out, weight_path);
      },
      py::arg("rig"), py::arg("out"), py::arg("registration"), py::arg("catalog"),
      py::arg("reference_camera"), py::arg("exposure"), py::arg("method"), py::arg("resample"),
      py::arg("clip_sigma"), py::arg("subtract_background"), py::arg("num_threads"),
      "Stacks one exposure of a rig (register/stack_rig.h StackRig; registration: a "
      "registration.json path or \"\", catalog: None with one) and writes OUT and its weight map "
      "(WriteStackFits) when stacked; returns the summary dict.");

  py::class_<BatchOptions>(m, "BatchOptions")
      .def(py::init<>())
      .def_readwrite("solve", &BatchOptions::solve)
      .def_readwrite("chain_length", &BatchOptions::chain_length)
      .def_readwrite("seed_max_move_deg", &BatchOptions::seed_max_move_deg)
      .def_readwrite("seed_pointing_tolerance_deg", &BatchOptions::seed_pointing_tolerance_deg)
      .def_readwrite("seed_focal_tolerance", &BatchOptions::seed_focal_tolerance)
      .def_readwrite("stars", &BatchOptions::stars)
      .def_readwrite("threads", &BatchOptions::threads)
      .def_readwrite("jobs", &BatchOptions::jobs)
      .def("check", &BatchOptions::Check);
  m.def("batch_read_manifest", [](const std::string& path) { return FramesToPython(ReadManifest(path)); });
  m.def("batch_frames_from_patterns",
        [](const std::vector<std::string>& patterns) { return FramesToPython(FramesFromPatterns(patterns)); });
  m.def("batch_plan", [](const py::object& frames, int chain_length) {
    std::vector<BatchFrame> f = FramesFromPython(frames);
    for (size_t i = 0; i < f.size(); ++i) f[i].index = static_cast<int>(i);
    PlanChains(f, chain_length);
    return FramesToPython(f);
  });
  m.def("batch_select_shard", [](const py::object& frames, int k, int n) {
    return FramesToPython(SelectShard(FramesFromPython(frames), k, n));
  });
  m.def(
      "batch_solve_frame",
      [](const py::object& frame, const py::object& previous, const BatchOptions& options,
         const Catalog& catalog) {
        options.Check();
        const BatchFrame f = FrameFromJson(PythonToJson(frame));
        const nlohmann::json prev = previous.is_none() ? nlohmann::json() : PythonToJson(previous);
        nlohmann::json line;
        {
          py::gil_scoped_release release;
          line = SolveFrame(f, f.seed_from >= 0 ? prev : nlohmann::json(), options, catalog);
        }
        return line.dump();
      },
      py::arg("frame"), py::arg("previous"), py::arg("options"), py::arg("catalog"),
      "Solves one planned frame, seeded from the previous frame's line; returns its JSON line (text).");
  m.def("batch_read_results", [](const std::string& dir) {
    nlohmann::json out = nlohmann::json::object();
    for (auto& [image, line] : ReadResults(dir)) out[image] = line;
    return JsonToPython(out);
  });
  py::class_<ResultsWriter, std::shared_ptr<ResultsWriter>>(m, "ResultsWriter")
      .def(py::init<const std::string&>())
      .def("append", [](ResultsWriter& w, const std::string& line_text) {
        w.Append(ParseJson(line_text, "a results line"));
      })
      .def_property_readonly("path", [](const ResultsWriter& w) { return w.path().string(); });
  m.def("batch_run", &RunBatchFromPython, py::arg("frames"), py::arg("done"), py::arg("options"),
        py::arg("catalog"), py::arg("writer"), py::arg("on_line"),
        "Runs planned frames through the C++ batch (batch/batch.h RunBatch: chains in order, "
        "seeded, jobs x threads of options), skipping those in done ({image: line}); each line "
        "goes to writer (a ResultsWriter, or None) and to on_line(text) as it is written. "
        "Returns this run's lines (JSON text).");
  m.def("batch_summary_table", [](const py::object& lines) {
    const nlohmann::json a = PythonToJson(lines);
    return SummaryTable(std::vector<nlohmann::json>(a.begin(), a.end()));
  });
}

}  // namespace skyreg::python
