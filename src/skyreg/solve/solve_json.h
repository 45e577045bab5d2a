// skyreg/solve/solve_json.h: the JSON document of a solve result (schema: docs/solve.md).
#pragma once

#include <nlohmann/json.hpp>

#include "skyreg/solve/solve.h"

namespace skyreg {

// Keys carry units (_deg, _arcsec, _px, _mm, _ms); quaternions are [w, x, y, z].
nlohmann::json SolveResultToJson(const SolveResult& result, const std::string& image_path);

// {"w":..,"x":..,"y":..,"z":..} for a rotation named target_from_source.
nlohmann::json QuaternionToJson(const Eigen::Quaterniond& q);

}  // namespace skyreg
