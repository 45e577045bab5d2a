// skyreg stack RIG.json --out STACK.fits [--registration registration.json]: register the rig's
// cameras (or take a registration an earlier `skyreg register` wrote), resample every image
// into the reference camera's frame (flux conserved) and co-add them (register/stack.h).
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include "skyreg/calibrate/wcs.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/image/image_io.h"
#include "skyreg/register/register.h"
#include "skyreg/register/register_io.h"
#include "skyreg/register/stack.h"
#include "skyreg/rig/rig.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"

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
  RegisterRigImagesAsInputs(rig);  // --out may not be one of them (util/output_file.h)
  StackOptions stack_options;
  stack_options.method = ParseStackMethod(a.method);
  stack_options.kernel = ParseResampleKernel(a.resample);
  stack_options.clip_sigma = a.clip_sigma;
  stack_options.subtract_background = !a.keep_background;
  stack_options.Check();
  int exposure = 0;
  if (!a.exposure.empty()) {
    const RigExposure& named = rig.Exposure(a.exposure);
    exposure = static_cast<int>(&named - rig.exposures.data());
  }
  // Each camera's registered model in the chosen exposure, from a fresh registration or from
  // the registration.json of an earlier `skyreg register` (no detection, no solve).
  struct Source {
    std::string camera;
    bool solved = false;
    std::string reason;
    CameraModel model;
    const Image* image = nullptr;
  };
  std::vector<Source> sources;
  std::vector<Image> images;
  int reference_camera = -1;
  std::string nothing;  // why there is nothing to stack
  Stopwatch clock;
  if (a.registration.empty()) {
    const Catalog catalog = a.catalog.empty() ? LoadDefaultCatalog() : LoadCatalogCached(a.catalog);
    RegisterOptions options;
    options.reference_camera = a.reference;
    images = ReadRigImages(rig);
    const RegistrationResult reg = RegisterImages(rig, images, catalog, options);
    if (!reg.summary.success) nothing = reg.summary.BriefReport();
    reference_camera = reg.reference_camera;
    for (size_t k = 0; k < reg.views.size(); ++k) {
      const RegisteredView& v = reg.views[k];
      if (v.exposure_index != exposure) continue;
      sources.push_back({v.camera, v.solved, v.solve.summary.reason, v.model, &images[k]});
    }
  } else {
    const RegistrationRecord record = ReadRegistrationFile(a.registration, rig);
    if (!record.success) nothing = a.registration + ": " + record.message;
    const std::string reference = a.reference.empty() ? record.reference_camera : a.reference;
    reference_camera = static_cast<int>(&rig.Camera(reference) - rig.cameras.data());
    images.reserve(rig.cameras.size());  // sources point into it
    for (size_t c = 0; c < rig.cameras.size(); ++c) {
      const RegisteredViewRecord* v = record.View(static_cast<int>(c), exposure);
      if (v == nullptr) continue;  // the registration has no view of it (no image)
      if (v->solved) images.push_back(ReadRigImage(rig, rig.cameras[c], rig.exposures[exposure]));
      sources.push_back({v->camera, v->solved, v->reason, v->model, v->solved ? &images.back() : nullptr});
    }
  }
  const double register_ms = clock.ElapsedMs();
  // Nothing registered is a correct "no" (exit 1), like an image that does not solve.
  if (!nothing.empty()) {
    std::cerr << "skyreg stack: " << a.rig << ": nothing to stack: " << nothing << "\n";
    exit_code = kExitNotSolved;
    return;
  }
  const Source* ref = nullptr;
  for (const Source& s : sources) {
    if (s.camera == rig.cameras[reference_camera].name) ref = &s;
  }
  if (ref == nullptr || !ref->solved) {
    std::cerr << "skyreg stack: " << a.rig << ": the reference camera \""
              << rig.cameras[reference_camera].name
              << "\" did not solve; choose another with --reference\n";
    exit_code = kExitNotSolved;
    return;
  }
  std::vector<StackInput> inputs;
  for (const Source& s : sources) {
    if (!s.solved) {
      std::cerr << "skyreg stack: " << s.camera << " not solved, left out: " << s.reason << "\n";
      continue;
    }
    inputs.push_back({s.camera, s.image, s.model});
  }
  clock.Restart();
  const StackResult stack = StackImages(inputs, ref->model, stack_options);
  const double stack_ms = clock.ElapsedMs();
  std::vector<FitsCard> cards = {
      {"STACKMTH", std::string(StackMethodName(stack_options.method)), "co-add method"},
      {"RESAMPLE", std::string(ResampleKernelName(stack_options.kernel)), "resampling kernel"},
      {"NSTACK", static_cast<long long>(inputs.size()), "images co-added"},
      {"REFCAM", ref->camera, "reference camera (output frame)"},
      {"BKGSUB", stack_options.subtract_background, "input backgrounds subtracted"},
      {"FLUXCONS", stack_options.conserve_flux, "flux conserved (Jacobian scaling)"}};
  for (size_t k = 0; k < stack.inputs.size(); ++k) {
    cards.push_back({"STKIN" + std::to_string(k + 1), stack.inputs[k].name, "input camera"});
  }
  const RigExposure& rig_exposure = rig.exposures[exposure];
  const ObservedFrame frame(
      SiteOf(rig), UtcOf(rig_exposure), WeatherOf(rig), EarthOrientationOf(rig));
  const WcsSolution wcs = FitTanSip(ref->model.intrinsics, ref->model.cam_from_enu, frame);
  WriteFitsF32(a.out, stack.stack, cards);
  AddWcsToFits(a.out, a.out, wcs);
  std::filesystem::path weight_path(a.out);
  weight_path.replace_extension(".weight.fits");
  WriteFitsF32(weight_path, stack.weight, cards);
  AddWcsToFits(weight_path.string(), weight_path.string(), wcs);
  if (!a.quiet) {
    std::printf("%s: stacked %zu image(s) into %s's frame (%s, %s) -> %s (+ %s)\n",
                a.rig.c_str(),
                inputs.size(),
                ref->camera.c_str(),
                StackMethodName(stack_options.method),
                ResampleKernelName(stack_options.kernel),
                a.out.c_str(),
                weight_path.string().c_str());
    for (const StackInputSummary& s : stack.inputs) {
      std::printf("  %-10s background %.1f ADU, noise %.2f ADU, coverage %.3f, flux scale %.4f\n",
                  s.name.c_str(),
                  s.background_adu,
                  s.noise_adu,
                  s.coverage_fraction,
                  s.mean_flux_scale);
    }
    double median = 0, noise = 0;
    RobustBackground(stack.stack, &median, &noise);
    std::printf(
        "  stack noise %.2f ADU; register %.0f ms, stack %.0f ms\n", noise, register_ms, stack_ms);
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
