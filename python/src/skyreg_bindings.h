// python/src/skyreg_bindings.h: helpers shared by the binding source files (internal).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "skyreg/image/image.h"

namespace skyreg::python {

// Takes the GIL and raises KeyboardInterrupt (py::error_already_set) when Ctrl-C was pressed.
// Call with the GIL released, between stages of a long call.
void CheckSignals();

// A numpy array (see skyreg_module.cc for the accepted dtypes and layouts) as a skyreg Image.
Image ImageFromArray(const pybind11::array& array);
// A numpy array, or a path (str / os.PathLike) read with ReadImage (FITS HDU `hdu`).
Image ImageFromObject(const pybind11::object& source, int hdu);
// float32 (rows, columns) copy of an Image.
pybind11::array_t<float> ArrayFromImage(const Image& image);

// JSON documents across the boundary (through Python's json module).
pybind11::object JsonToPython(const nlohmann::json& document);
nlohmann::json PythonToJson(const pybind11::object& object);

// The solve's field (centre RA/Dec, size, pixel scale, orientation, parity) through its WCS
// header cards (field.cc); a dict of the names SolveResult.field documents.
pybind11::dict FieldOfWcs(const std::vector<std::string>& cards, int width, int height);

// Solve, register and batch bindings (solve_bindings.cc).
void BindSolve(pybind11::module_& m);
// skyreg.calibrate_night (night_bindings.cc).
void BindNight(pybind11::module_& m);

}  // namespace skyreg::python
