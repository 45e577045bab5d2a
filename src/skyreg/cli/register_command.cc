// skyreg register RIG.json --out DIR: solve every camera of a rig, register them jointly and
// write registration.json, per-view solutions and WCS files, footprint and residual PNGs
// (register/register.h, docs/register.md).
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/register/register.h"
#include "skyreg/register/register_io.h"
#include "skyreg/rig/rig.h"
#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"

namespace skyreg::cli {
namespace {

struct RegisterArgs {
  std::string rig;
  std::string out;
  std::string catalog;
  std::string reference;
  double pointing_tol_deg = 1.0;
  double seeded_tol_deg = 0.5;
  double focal_tol = 0.10;
  bool no_seed = false;
  bool no_joint = false;
  int dense_map_step = 0;
  bool timing = false;
  bool quiet = false;
};

void RunRegister(const RegisterArgs& a, int& exit_code) {
  const Rig rig = ReadRigFile(a.rig);
  RegistrationOutputOptions out_options;
  out_options.dense_map_step_px = a.dense_map_step;
  // No output may replace one of the rig's images, refused before any work (util/output_file.h).
  AddRigImageInputs(rig, CommandFileRoles());
  CommandFileRoles().AddOutputsIn(a.out, RegistrationOutputNames(rig, out_options), "--out");
  const Catalog catalog = a.catalog.empty() ? LoadDefaultCatalog() : LoadCatalogCached(a.catalog);
  RegisterOptions options;
  options.solve.pointing_tolerance_deg = a.pointing_tol_deg;
  options.solve.focal_tolerance = a.focal_tol;
  options.seeded_pointing_tolerance_deg = a.seeded_tol_deg;
  options.seed = !a.no_seed;
  options.joint = !a.no_joint;
  options.reference_camera = a.reference;
  const RegistrationResult result = RegisterRig(rig, catalog, options);
  WriteRegistration(result, rig, a.out, out_options);
  if (!a.quiet) {
    std::cout << a.rig << ": " << result.summary.BriefReport() << "\n";
    for (const RegisteredView& v : result.views) {
      std::printf("  %-10s %-8s %s%s\n",
                  v.camera.c_str(),
                  v.exposure.c_str(),
                  v.solve.summary.BriefReport().c_str(),
                  v.seeded ? " (seeded)" : "");
    }
    for (const RegisteredCamera& c : result.cameras) {
      if (!c.registered) continue;
      std::printf(
          "  camera %-10s focal %.3f +- %.3f mm  offset pan %+.4f tilt %+.4f roll %+.4f deg "
          "(+- %.1f, %.1f, %.1f arcsec)%s\n",
          c.name.c_str(),
          c.focal_mm.value,
          c.focal_mm.sigma,
          c.pan_deg.value,
          c.tilt_deg.value,
          c.roll_deg.value,
          c.pan_deg.sigma * 3600,
          c.tilt_deg.sigma * 3600,
          c.roll_deg.sigma * 3600,
          c.gauge ? " [gauge]" : "");
    }
    for (const RegisteredExposure& e : result.exposures) {
      if (!e.registered || !e.has_reported) continue;
      std::printf(
          "  mount %-8s pointing error az %+.1f (on sky) el %+.1f roll %+.1f total %.1f arcsec\n",
          e.name.c_str(),
          e.az_error_arcsec,
          e.el_error_arcsec,
          e.roll_error_arcsec,
          e.total_error_arcsec);
    }
    for (const CameraPair& p : result.pairs) {
      std::printf(
          "  pair %s <- %s %s: %zu common stars, rms %.3f px/axis, max %.3f px; rotation "
          "[%.1f %.1f %.1f] +- [%.1f %.1f %.1f] arcsec; overlap %.2f, gap %.3f deg\n",
          p.camera_i.c_str(),
          p.camera_j.c_str(),
          p.exposure.c_str(),
          p.stars.size(),
          p.rms_px,
          p.max_px,
          p.rotation_arcsec[0],
          p.rotation_arcsec[1],
          p.rotation_arcsec[2],
          p.rotation_sigma_arcsec[0],
          p.rotation_sigma_arcsec[1],
          p.rotation_sigma_arcsec[2],
          p.overlap.fraction_j_in_i,
          p.overlap.gap_deg);
    }
    std::cout << "  wrote " << a.out << "/registration.json\n";
  }
  if (a.timing) {
    std::printf(
        "timing: read %.1f ms, solve %.1f ms, joint %.1f ms, pairs %.1f ms, total %.1f ms\n",
        result.timings.read_ms,
        result.timings.solve_ms,
        result.timings.joint_ms,
        result.timings.pairs_ms,
        result.timings.total_ms);
    for (const RegisteredView& v : result.views) {
      std::printf("  %-10s detect %.1f predict %.1f identify %.1f calibrate %.1f total %.1f ms\n",
                  v.camera.c_str(),
                  v.solve.timings.detect_ms,
                  v.solve.timings.predict_ms,
                  v.solve.timings.identify_ms,
                  v.solve.timings.calibrate_ms,
                  v.solve.timings.total_ms);
    }
  }
  exit_code = result.summary.success ? kExitOk : kExitNotSolved;
}

}  // namespace

void AddRegisterCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RegisterArgs>();
  CLI::App* sub = app.add_subcommand(
      "register",
      "Solve every camera of a rig from the stars (the first solution seeds the others), register\n"
      "them in one joint fit and write registration.json, per-view solutions and WCS files and\n"
      "PNGs into --out (docs/register.md). Exit 0 registered, 1 nothing solved, 2 error.");
  sub->add_option("rig", args->rig, "Rig file (docs/rig-file.md) with image paths")
      ->required()
      ->check(InputPath("rig file"));
  sub->add_option("--out", args->out, "Output folder")->required()->check(NonEmpty());
  sub->add_option("--catalog", args->catalog, "Star catalogue file (default: KStars stars.dat)")
      ->check(NonEmpty());
  sub->add_option(
      "--reference", args->reference, "Reference (gauge and seed) camera (default: the first)");
  sub->add_option("--pointing-tol-deg",
                  args->pointing_tol_deg,
                  "Pointing tolerance of the first camera's solve, degrees (0, 30], default 1")
      ->check(FiniteIn(0, 30, true));
  sub->add_option("--seeded-tol-deg",
                  args->seeded_tol_deg,
                  "Pointing tolerance of the seeded cameras, degrees (0, 30], default 0.5")
      ->check(FiniteIn(0, 30, true));
  sub->add_option("--focal-tol", args->focal_tol, "Allowed relative focal-length error [0, 0.5), default 0.10")
      ->check(FiniteIn(0, 0.499999));
  sub->add_flag("--no-seed", args->no_seed, "Solve every camera from the reported pointing alone");
  sub->add_flag("--no-joint", args->no_joint, "Keep each camera's own calibration (no joint fit)");
  sub->add_option("--dense-maps",
                  args->dense_map_step,
                  "Also write dense pixel maps of every pair, sampled every N pixels (0 = none)")
      ->check(IntIn(0, 100000));
  sub->add_flag("--timing", args->timing, "Print the wall time of every stage");
  sub->add_flag("--quiet", args->quiet, "No summary on stdout");
  sub->callback([args, &exit_code]() { RunRegister(*args, exit_code); });
}

}  // namespace skyreg::cli
