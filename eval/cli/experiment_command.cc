// `skyreg experiment identify`: measures the identification and calibration targets (issues 5
// and 6) end to end on simulated frames with known truth (experiment/). docs/experiments.md.
// `skyreg experiment paper`: the paper's Figs. 5-8 and the sweeps beyond them, written as
// DIR/summary.json and, through tools/paper_report/paper_report.py, PNG plots and report.html.
#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include "eval/cli/eval_command.h"
#include "eval/experiment/experiment.h"
#include "eval/experiment/paper.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/timer.h"
#include <algorithm>
#include <memory>

namespace skyreg::cli {
namespace {

struct ExperimentArgs {
  std::string preset;
  std::string mode = "starlist";
  std::string focal_prior;
  std::string json_out;
  std::string catalog;
  bool with_frames = false;
  bool progress = false;
  experiment::ExperimentOptions options;
};

void ParseFocalPrior(const std::string& text, experiment::ExperimentOptions* o) {
  double a = 0, b = 0, step = 0;
  char tail = 0;
  SKYREG_REQUIRE(std::sscanf(text.c_str(), "%lf:%lf:%lf%c", &a, &b, &step, &tail) == 3 && step > 0,
                 "--focal-prior-mm: expected A:B:STEP in mm with STEP > 0, got \"" << text << "\"");
  o->focal_prior_min_mm = a;
  o->focal_prior_max_mm = b;
  o->focal_prior_step_mm = step;
}

int RunExperimentIdentify(ExperimentArgs args, CLI::App* sub) {
  experiment::ExperimentOptions& o = args.options;
  auto given = [sub](const char* name) { return sub->get_option(name)->count() > 0; };
  // Presets set defaults; options given on the command line win.
  if (args.preset == "paper" || args.preset == "random") {
    if (!given("--focal-prior-mm") && !given("--focal-error")) args.focal_prior = "392.5:407.5:0.5";
    if (!given("--pointing-error-deg")) o.mount_error_deg = 0.05;
  } else if (args.preset == "wide-prior") {
    if (!given("--pointing-error-deg")) o.mount_error_deg = 2.0;
    if (!given("--focal-error") && !given("--focal-prior-mm")) o.focal_error = 0.10;
    // Per-axis az and el errors of E move the boresight by up to E * sqrt(1 + cos^2 el):
    // 2.47 deg for E = 2 at el 43.6 deg, so the search must be wider than 2 deg.
    if (!given("--pointing-tol-deg")) o.solve.pointing_tolerance_deg = 1.25 * o.mount_error_deg;
  } else {
    SKYREG_REQUIRE(args.preset.empty(), "--preset: expected paper, wide-prior or random, got \"" << args.preset << "\"");
  }
  if (args.preset == "random") {
    if (!given("--frames")) o.frames = 1000;
    args.mode = "random";
  }
  if (!args.focal_prior.empty()) ParseFocalPrior(args.focal_prior, &o);
  SKYREG_REQUIRE(!(o.focal_prior_step_mm > 0 && o.focal_error > 0), "give --focal-prior-mm or --focal-error, not both");
  // The identification's focal search must cover the prior's error: f_true / f_prior - 1 is
  // at most e / (1 - e) for a prior f_true * (1 +- e).
  if (!given("--focal-tol") && o.focal_error > 0) {
    o.solve.focal_tolerance = std::max(o.solve.focal_tolerance, o.focal_error / (1 - o.focal_error) + 0.01);
  }
  if (args.mode == "starlist") {
    o.mode = experiment::FrameMode::kStarList;
  } else if (args.mode == "render") {
    o.mode = experiment::FrameMode::kRender;
  } else if (args.mode == "random") {
    o.mode = experiment::FrameMode::kRandom;
  } else {
    SKYREG_REQUIRE(false, "--mode: expected starlist, render or random, got \"" << args.mode << "\"");
  }
  const Catalog catalog = args.catalog.empty() ? LoadDefaultCatalog() : LoadCatalogCached(args.catalog);
  experiment::FrameCallback progress;
  if (args.progress) {
    progress = [](const experiment::FrameOutcome& f) {
      std::cerr << "frame " << f.index << ": " << (f.solved ? (f.false_frame ? "FALSE" : "solved") : "not solved")
                << ", " << f.score.correct << "/" << f.score.with_counterpart << " correct, " << f.score.wrong
                << " wrong, mapping rms " << f.mapping.rms_px << " px, " << f.timings.total_ms << " ms ("
                << f.reason << ")\n";
    };
  }
  const experiment::ExperimentReport report = experiment::RunIdentifyExperiment(o, catalog, progress);
  std::cout << experiment::ReportTable(report);
  if (!args.json_out.empty()) {
    const nlohmann::json j = experiment::ReportToJson(report, args.with_frames);
    if (args.json_out == "-") {
      std::cout << j.dump(2) << "\n";
    } else {
      WriteFileAtomically(args.json_out, j.dump(2) + "\n");
    }
  }
  return kExitOk;
}

struct PaperArgs {
  std::string out;
  std::string only;
  std::string catalog;
  std::string report_script;
  bool no_report = false;
  experiment::PaperOptions options;
};

std::string FormatDuration(double s) {
  char buf[32];
  const long t = std::lround(std::max(0.0, s));
  if (t >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  }
  return buf;
}

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// A bar with ETA on a terminal, a log line per step (and every 5 %) otherwise.
class PaperProgressPrinter {
 public:
  PaperProgressPrinter() : tty_(isatty(fileno(stderr)) != 0) {}
  void operator()(const experiment::PaperProgress& p) {
    const double elapsed = watch_.ElapsedS();
    const double eta = p.fraction > 0.002 ? elapsed * (1 - p.fraction) / p.fraction : 0;
    const std::string label = p.part + ": " + p.step;
    if (tty_) {
      constexpr int kWidth = 30;
      const int filled = static_cast<int>(p.fraction * kWidth);
      std::string bar(filled, '#');
      bar.resize(kWidth, '.');
      std::fprintf(stderr, "\r[%s] %5.1f %%  elapsed %s  ETA %s  %-40.40s", bar.c_str(), 100 * p.fraction,
                   FormatDuration(elapsed).c_str(), FormatDuration(eta).c_str(), label.c_str());
      open_line_ = p.fraction < 1;
      if (!open_line_) std::fprintf(stderr, "\n");
      std::fflush(stderr);
      return;
    }
    const int percent_bucket = static_cast<int>(p.fraction * 20);
    if (label != last_label_ || percent_bucket != last_bucket_) {
      std::fprintf(stderr, "experiment paper: %5.1f %% elapsed %s ETA %s  %s\n", 100 * p.fraction,
                   FormatDuration(elapsed).c_str(), FormatDuration(eta).c_str(), label.c_str());
      last_label_ = label;
      last_bucket_ = percent_bucket;
    }
  }
  void Finish() {
    if (tty_ && open_line_) std::fprintf(stderr, "\n");
  }

 private:
  bool tty_;
  Stopwatch watch_;
  std::string last_label_;
  int last_bucket_ = -1;
  bool open_line_ = false;  // the bar was drawn and not ended with a newline
};

int RunExperimentPaper(PaperArgs args) {
  experiment::PaperOptions& o = args.options;
  o.out_dir = args.out;
  if (!args.only.empty()) {
    for (const std::string& part : Split(args.only, ',')) {
      if (!part.empty()) o.only.push_back(part);
    }
  }
  o.Check();
  std::filesystem::create_directories(o.out_dir);
  const Catalog catalog = args.catalog.empty() ? LoadDefaultCatalog() : LoadCatalogCached(args.catalog);
  const std::string started = UtcNow();
  const Stopwatch wall;
  const double cpu_start = CpuSeconds();
  auto printer = std::make_shared<PaperProgressPrinter>();
  nlohmann::json summary =
      experiment::RunPaperStudy(o, catalog, [printer](const experiment::PaperProgress& p) { (*printer)(p); });
  printer->Finish();
  double load[3] = {0, 0, 0};
  if (getloadavg(load, 3) < 0) load[0] = load[1] = load[2] = NAN;
  summary["run"] = {{"started_utc", started},
                    {"finished_utc", UtcNow()},
                    {"wall_s", wall.ElapsedS()},
                    {"cpu_s", CpuSeconds() - cpu_start},
                    {"load_average_at_end", {load[0], load[1], load[2]}},
                    {"cores", sysconf(_SC_NPROCESSORS_ONLN)},
                    {"only", args.only}};
  const std::filesystem::path json_path = o.out_dir / "summary.json";
  WriteFileAtomically(json_path, summary.dump(1) + "\n");
  std::cout << "wrote " << json_path.string() << "\n";
  if (args.no_report) return kExitOk;
  const std::string script = args.report_script.empty() ? experiment::DefaultReportScript().string() : args.report_script;
  SKYREG_REQUIRE(std::filesystem::exists(script), "--report-script: " << script << " does not exist");
  const std::string command = "/usr/bin/python3 '" + script + "' '" + o.out_dir.string() + "'";
  const int rc = std::system(command.c_str());
  SKYREG_REQUIRE(rc == 0, "the report script failed (" << command << ", status " << rc
                                                       << "); summary.json is written; it needs /usr/bin/python3 "
                                                          "with matplotlib (Debian python3-matplotlib)");
  std::cout << "wrote " << (o.out_dir / "report.html").string() << "\n";
  return kExitOk;
}

}  // namespace

void AddExperimentCommand(CLI::App& app, int& exit_code) {
  CLI::App* group = app.add_subcommand("experiment", "Measure the project's targets on simulated frames with known truth");
  group->require_subcommand(1);
  CLI::App* sub = group->add_subcommand(
      "identify",
      "Identification and calibration targets (issues 5, 6) over N simulated frames of one camera:\n"
      "star identification rate, false identifications, frames identified, false frames (a truth star\n"
      "mapped > 5 px off), focal error, mapping error vs truth, re-projection / injected centroid RMS,\n"
      "focal honesty RMS(err/sigma), median stage timings. Prints a table; --json writes the figures.\n"
      "The reported pointing is the true mount (az, el, roll) plus a per-axis uniform error drawn here.\n"
      "Exit code 0 when the run completed (whatever the figures); docs/experiments.md.");
  auto args = std::make_shared<ExperimentArgs>();
  experiment::ExperimentOptions& o = args->options;
  sub->add_option("--preset", args->preset,
                  "paper: focal prior 392.5:407.5:0.5 mm, mount error 0.05 deg; wide-prior: mount error 2 deg, "
                  "focal error 10 %, pointing tolerance 1.25 x error; random: 1000 frames of random positions "
                  "with the paper's hints (never to be identified). Explicit options override.");
  sub->add_option("--frames", o.frames, "Number of frames")->capture_default_str();
  sub->add_option("--seed", o.seed, "Seed; frame k uses DeriveSeed(seed, k)")->capture_default_str();
  sub->add_option("--mode", args->mode,
                  "starlist: truth positions + centroid noise + magnitude dropout, SolveDetections (fast); "
                  "render: SimulateRig + SolveImage (slow); random: random non-sky positions")
      ->capture_default_str();
  sub->add_option("--pointing-error-deg", o.mount_error_deg,
                  "Reported mount error: each of az, el, roll uniform in [-E, E] degrees")->capture_default_str();
  sub->add_option("--focal-prior-mm", args->focal_prior, "Nominal focal grid A:B:STEP mm, cycled over the frames");
  sub->add_option("--focal-error", o.focal_error, "Nominal focal = true * (1 + U(-F, F))");
  sub->add_option("--pointing-tol-deg", o.solve.pointing_tolerance_deg, "Solve: pointing tolerance, degrees")
      ->capture_default_str();
  sub->add_option("--focal-tol", o.solve.focal_tolerance,
                  "Solve: focal tolerance |f/f_nominal - 1| (default: 0.10, or widened to cover --focal-error)")
      ->capture_default_str();
  sub->add_option("--centroid-sigma-px", o.centroid_sigma_px, "starlist: Gaussian centroid noise per axis, px")
      ->capture_default_str();
  sub->add_option("--dropout-mag50", o.dropout_mag50,
                  "starlist: magnitude at which half the stars are dropped (logistic, width 0.15 mag; "
                  "1 % of bright stars dropped too)")
      ->capture_default_str();
  sub->add_option("--scenario", o.scenario, "Simulation scenario (skyreg simulate --list-scenarios)")->capture_default_str();
  sub->add_option("--camera", o.camera, "Camera of the scenario (default: the first)");
  sub->add_option("--catalog", args->catalog, "Catalogue file (default: the default catalogue)");
  sub->add_option("--json", args->json_out, "Write the figures as JSON to this file ('-' = stdout)");
  sub->add_flag("--frames-json", args->with_frames, "Include every frame's figures in the JSON");
  sub->add_flag("--progress", args->progress, "One line per frame on stderr");
  sub->callback([args, sub, &exit_code]() { exit_code = RunExperimentIdentify(*args, sub); });

  CLI::App* paper = group->add_subcommand(
      "paper",
      "The paper's experiments (Zhang et al. 2017, Figs. 5-8) reproduced on simulated frames, and\n"
      "sweeps beyond the paper (mount error, focal error, centroid noise, star count, double stars,\n"
      "hot pixels, cloud, lens distortion) until they break. Writes DIR/summary.json (every figure with\n"
      "the paper's value beside it), PNG plots and DIR/report.html. --frames N: rendered frames per\n"
      "Fig. 6 reading, the other parts scale from it (2: a quick look of about a minute; 100: the\n"
      "full study). The same seed gives the same numbers (timings aside). docs/experiments.md.");
  auto pargs = std::make_shared<PaperArgs>();
  paper->add_option("--out", pargs->out, "Output directory (created)")->required();
  paper->add_option("--frames", pargs->options.frames, "N: rendered frames per Fig. 6 reading; the rest scales")
      ->capture_default_str();
  paper->add_option("--seed", pargs->options.seed, "Seed of the whole study")->capture_default_str();
  paper->add_option("--only", pargs->only,
                    "Comma-separated parts: fig5,fig6,fig7,fig8,mount,focal,centroid,stars,doubles,hot,cloud,distortion");
  paper->add_option("--catalog", pargs->catalog, "Catalogue file (default: the default catalogue)");
  paper->add_option("--report-script", pargs->report_script, "Report script (default: this tree's tools/paper_report/paper_report.py)");
  paper->add_flag("--no-report", pargs->no_report, "Write summary.json only");
  paper->callback([pargs, &exit_code]() { exit_code = RunExperimentPaper(*pargs); });
}

}  // namespace skyreg::cli
