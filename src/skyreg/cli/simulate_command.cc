// `skyreg simulate`: renders a rig (or a named scenario) with ground truth (simulate/).
#include <limits>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/util/error.h"

namespace skyreg::cli {
namespace {

struct SimulateArgs {
  std::string rig;
  std::string scenario;
  std::string out;
  std::string catalog;
  long long seed = -1;
  bool list = false;
  bool json = false;
};

int RunSimulate(const SimulateArgs& args) {
  if (args.list) {
    for (const auto& s : simulate::ListScenarios()) std::cout << s.name << "  " << s.summary << "\n";
    return kExitOk;
  }
  SKYREG_REQUIRE(args.rig.empty() != args.scenario.empty(),
                 "simulate: give exactly one of --rig RIG.json and --scenario NAME "
                 "(--list-scenarios lists the names)");
  SKYREG_REQUIRE(!args.out.empty(), "simulate: --out DIR is required");
  const Rig rig = args.rig.empty()
                      ? ParseRig(simulate::ScenarioRig(args.scenario), "scenario " + args.scenario)
                      : ReadRigFile(args.rig);
  const Catalog catalog = args.catalog.empty() ? LoadDefaultCatalog() : LoadCatalogCached(args.catalog);
  simulate::SimulateOptions options;
  if (args.seed >= 0) options.seed = static_cast<uint64_t>(args.seed);
  const simulate::SimulationResult result = simulate::SimulateRig(rig, catalog, options);
  const auto written = simulate::WriteSimulation(result, args.out);

  nlohmann::json summary{{"out_dir", args.out}, {"seed", result.seed}, {"images", nlohmann::json::array()}};
  for (const simulate::SimulatedImage& image : result.images) {
    size_t in_image = 0, saturated = 0, companions = 0;
    for (const simulate::TruthStar& s : image.stars) {
      if (!s.star.in_image) continue;
      ++in_image;
      saturated += s.render.saturated;
      companions += s.companion;
    }
    summary["images"].push_back({{"fits", image.stem + ".fits"},
                                 {"camera", image.camera},
                                 {"exposure", image.exposure},
                                 {"stars_in_image", in_image},
                                 {"saturated", saturated},
                                 {"companions", companions},
                                 {"hot_pixels", image.render.hot_pixels.size()},
                                 {"pointing_reported", image.truth["pointing_reported"]}});
  }
  if (args.json) {
    std::cout << summary.dump(2) << "\n";
  } else {
    std::cout << "simulated " << result.images.size() << " image(s), seed " << result.seed << ", into "
              << args.out << " (user rig: " << args.out << "/rig.json)\n";
    for (const auto& i : summary["images"]) {
      std::cout << "  " << i["fits"].get<std::string>() << ": " << i["stars_in_image"] << " stars ("
                << i["saturated"] << " saturated, " << i["companions"] << " injected companions), "
                << i["hot_pixels"] << " hot pixels\n";
    }
  }
  return kExitOk;
}

}  // namespace

void AddSimulateCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* sub = app.add_subcommand(
      "simulate",
      "Render star-field images with ground truth from a rig file or a named scenario "
      "(docs/simulate.md)");
  sub->add_option("--rig", args->rig, "Rig file whose `simulation` object gives the truth");
  sub->add_option("--scenario", args->scenario, "A preset instead of --rig (see --list-scenarios)");
  sub->add_option("--out", args->out, "Output directory (created when missing)");
  sub->add_option("--seed", args->seed, "Random seed (default: simulation.seed, else 1)")
      ->check(IntIn(0, std::numeric_limits<long long>::max()));
  sub->add_option("--catalog", args->catalog, "Star catalogue file (default: KStars stars.dat)");
  sub->add_flag("--list-scenarios", args->list, "List the presets and exit");
  sub->add_flag("--json", args->json, "Print the summary as JSON");
  sub->callback([args, &exit_code]() { exit_code = RunSimulate(*args); });
}

}  // namespace skyreg::cli
