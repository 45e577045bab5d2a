// skyreg/simulate/scenarios.h: named simulation presets (`skyreg simulate --scenario NAME`).
//
// Each preset is a complete rig document (rig/rig.h) with a `simulation` object
// (simulation_config.h); docs/simulate.md describes every one. Presets are fixed: tests and
// later stages rely on their numbers. ScenarioRig throws InputError listing the names for an
// unknown one.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace skyreg::simulate {

struct ScenarioInfo {
  std::string name;
  std::string summary;  // one line
};

std::vector<ScenarioInfo> ListScenarios();
nlohmann::json ScenarioRig(std::string_view name);

}  // namespace skyreg::simulate
