// skyreg stack RIG.json --out STACK.fits [--registration registration.json]: register the rig's
// cameras (or take a registration an earlier `skyreg register` wrote), resample every image
// into the reference camera's frame (flux conserved) and co-add them. The work is one library
// call (register/stack_rig.h StackRig, WriteStackFits); this file parses and prints.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include "skyreg/cli/command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/register/stack.h"
#include "skyreg/register/stack_rig.h"
#include "skyreg/rig/rig.h"
#include "skyreg/util/output_file.h"

namespace skyreg::cli {
namespace {

struct StackArgs {
  std::string rig;
  std::string out;
  std::string reference;
  std::string exposure;
  std::string method = "mean";
  std::string resample = "lanczos3";
  std::string catalog;
  std::string registration;
  double clip_sigma = 3.0;
  bool keep_background = false;
  bool quiet = false;
};

void RunStack(const StackArgs& a, int& exit_code) {
  const Rig rig = ReadRigFile(a.rig);
  StackRigOptions options;
  options.stack.method = ParseStackMethod(a.method);
  options.stack.kernel = ParseResampleKernel(a.resample);
  options.stack.clip_sigma = a.clip_sigma;
  options.stack.subtract_background = !a.keep_background;
  options.reference_camera = a.reference;
  options.exposure = a.exposure;
  options.registration_path = a.registration;
  options.catalog_path = a.catalog;
  // --out and its weight map may not be an input (util/output_file.h), refused before any work.
  AddStackFileRoles(rig, options, a.out, "--out", CommandFileRoles());
  const StackRigResult result = StackRig(rig, options);
  // Nothing registered, or the reference not solved, is a correct "no" (exit 1).
  if (result.nothing_registered) {
    std::cerr << "skyreg stack: " << a.rig << ": nothing to stack: " << result.reason << "\n";
    exit_code = kExitNotSolved;
    return;
  }
  if (!result.stacked) {
    std::cerr << "skyreg stack: " << a.rig << ": " << result.reason
              << "; choose another with --reference\n";
    exit_code = kExitNotSolved;
    return;
  }
  for (const StackLeftOut& s : result.left_out) {
    std::cerr << "skyreg stack: " << s.camera << " not solved, left out: " << s.reason << "\n";
  }
  const std::filesystem::path weight_path = WriteStackFits(result, a.out);
  if (!a.quiet) {
    std::printf("%s: stacked %zu image(s) into %s's frame (%s, %s) -> %s (+ %s)\n",
                a.rig.c_str(),
                result.stack.inputs.size(),
                result.reference_camera.c_str(),
                StackMethodName(options.stack.method),
                ResampleKernelName(options.stack.kernel),
                a.out.c_str(),
                weight_path.string().c_str());
    for (const StackInputSummary& s : result.stack.inputs) {
      std::printf("  %-10s background %.1f ADU, noise %.2f ADU, coverage %.3f, flux scale %.4f\n",
                  s.name.c_str(),
                  s.background_adu,
                  s.noise_adu,
                  s.coverage_fraction,
                  s.mean_flux_scale);
    }
    std::printf("  stack noise %.2f ADU; register %.0f ms, stack %.0f ms\n",
                result.stack_noise_adu,
                result.register_ms,
                result.stack_ms);
  }
  exit_code = kExitOk;
}

}  // namespace

void AddStackCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<StackArgs>();
  CLI::App* sub = app.add_subcommand(
      "stack",
      "Register a rig's cameras (or reuse --registration) and co-add their images in the reference camera's frame,\n"
      "conserving flux; writes STACK.fits (float, with the reference camera's TAN-SIP WCS) and\n"
      "STACK.weight.fits (inputs per pixel). Exit 0 stacked, 1 nothing registered (or the reference camera did not solve), 2 error.");
  sub->add_option("rig", args->rig, "Rig file with image paths")->required()->check(InputPath("rig file"));
  sub->add_option("--out", args->out, "Output FITS file")->required()->check(OutputPath("--out"));
  sub->add_option("--reference", args->reference, "Reference camera (default: the first)");
  sub->add_option("--exposure", args->exposure, "Exposure to stack (default: the first)");
  sub->add_option("--method", args->method, "mean (default), median or sigma-clip");
  sub->add_option("--resample", args->resample, "lanczos3 (default) or bilinear");
  sub->add_option("--clip-sigma", args->clip_sigma, "Sigma-clip threshold (default 3)")
      ->check(Positive(1e6));
  sub->add_flag("--keep-background",
                args->keep_background,
                "Do not subtract each image's median background before resampling");
  sub->add_option("--catalog", args->catalog, "Star catalogue file (default: KStars stars.dat)")
      ->check(InputPath("--catalog"));
  sub->add_option("--registration", args->registration,
                  "Stack with the cameras of this registration.json (from `skyreg register` on the "
                  "same rig) instead of registering again")
      ->check(CLI::ExistingFile)
      ->check(InputPath("--registration"));
  sub->add_flag("--quiet", args->quiet, "No summary on stdout");
  sub->callback([args, &exit_code]() { RunStack(*args, exit_code); });
}

}  // namespace skyreg::cli
