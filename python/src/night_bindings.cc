// python/src/night_bindings.cc: skyreg._skyreg.calibrate_night (night/night.h, docs/night.md).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/image/image_io.h"
#include "skyreg/night/night.h"
#include "skyreg/night/night_io.h"
#include "skyreg/night/sky_obstruction.h"
#include "skyreg/rig/rig.h"
#include "skyreg/solve/hints.h"
#include "skyreg_bindings.h"

namespace py = pybind11;

namespace skyreg::python {
namespace {

// One frame of skyreg.calibrate_night: {"image": path or array, "hints": dict, "name": str}
// (the Python layer makes that dict of a plain path or array). A path's FITS header gives the
// hints the caller's do not (solve/hints.h HintsForImageFile).
NightFrame FrameFromDict(const py::dict& d, size_t k) {
  NightFrame f;
  const std::string where = "frames[" + std::to_string(k) + "]";
  if (d.contains("name") && !d["name"].is_none()) f.name = py::str(d["name"]);
  const SolveHints caller = d.contains("hints") && !d["hints"].is_none()
                                ? HintsFromJson(PythonToJson(d["hints"]), where + " hints")
                                : SolveHints();
  const py::object image = d["image"];
  if (py::isinstance<py::array>(image)) {
    f.image = ImageFromArray(image.cast<py::array>());
    f.hints = caller;
  } else {
    const std::string path = py::str(py::module_::import("os").attr("fspath")(image));
    f.image_path = path;
    f.image = ReadImage(path);
    f.hints = HintsForImageFile(caller, path);
  }
  return f;
}

}  // namespace

void BindNight(py::module_& m) {
  m.def(
      "calibrate_night",
      [](const py::object& source, const Catalog& catalog, const std::string& attitude,
         double pointing_tol_deg, double seeded_tol_deg, bool seed, int num_threads,
         const std::string& out, bool learn_mask) {
        // The options first: a bad value is refused before any image is read.
        NightOptions options;
        options.attitude = ParseNightAttitude(attitude, "attitude");
        options.solve.pointing_tolerance_deg = pointing_tol_deg;
        options.seeded_pointing_tolerance_deg = seeded_tol_deg;
        options.seed = seed;
        options.num_threads = num_threads;
        options.Check();
        std::vector<NightFrame> frames;
        if (py::isinstance<py::list>(source)) {
          const py::list list = source.cast<py::list>();
          for (size_t k = 0; k < list.size(); ++k) frames.push_back(FrameFromDict(list[k].cast<py::dict>(), k));
        } else if (py::isinstance<py::dict>(source)) {
          frames = NightFramesFromRig(ParseRig(PythonToJson(source), "<rig dict>"));
        } else {
          const std::string path = py::str(py::module_::import("os").attr("fspath")(source));
          frames = NightFramesFromRig(ReadRigFile(path));
        }
        // No output may replace a frame's image, refused before any work (util/output_file.h).
        FileRoles roles;
        if (!out.empty()) AddNightFileRoles(frames, out, learn_mask, "out", roles);
        nlohmann::json document;
        std::optional<SkyObstruction> obstruction;
        {
          py::gil_scoped_release release;
          const NightResult result = CalibrateNight(frames, catalog, options);
          CheckSignals();
          if (learn_mask) obstruction = LearnSkyObstruction(result, catalog);
          document = NightToJson(result);
          if (obstruction) document["sky_obstruction"] = SkyObstructionToJson(*obstruction);
          if (!out.empty()) WriteNight(result, out, obstruction ? &*obstruction : nullptr);
        }
        // (document, the learned mask as height x width bytes 255 sky / 0 masked, or None).
        py::object mask = py::none();
        if (obstruction && obstruction->learned) {
          std::string bytes(obstruction->mask.sky.size(), '\0');
          for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = obstruction->mask.sky[i] ? char(255) : char(0);
          mask = py::make_tuple(py::bytes(bytes), obstruction->mask.height, obstruction->mask.width);
        }
        return py::make_tuple(JsonToPython(document), mask);
      },
      py::arg("frames"), py::arg("catalog"), py::arg("attitude") = "tied",
      py::arg("pointing_tolerance_deg") = 1.0, py::arg("seeded_pointing_tolerance_deg") = 1.0,
      py::arg("seed") = true, py::arg("num_threads") = 2, py::arg("out") = "", py::arg("learn_mask") = false,
      "One camera model from a night of frames of a fixed camera (night/night.h): frames is a rig "
      "(path or dict) or a list of {image, hints, name} dicts; returns (the night.json document, "
      "the learned sky mask as (bytes, height, width) or None; night/sky_obstruction.h).");
}

}  // namespace skyreg::python
