#include "skyreg/register/stack_rig.h"

#include <optional>

#include "skyreg/register/register_io.h"
#include "skyreg/sky/observed.h"
#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"
#include "skyreg/util/timer.h"

namespace skyreg {
namespace {

// One camera's registered model in the stacked exposure.
struct Source {
  std::string camera;
  bool solved = false;
  std::string reason;
  CameraModel model;
  const Image* image = nullptr;
};

}  // namespace

void StackRigOptions::Check() const {
  stack.Check();
  if (registration_path.empty()) register_options.Check();
}

StackRigResult StackRig(const Rig& rig, const StackRigOptions& options, const Catalog* catalog) {
  options.Check();
  StackRigResult result;
  if (!options.exposure.empty()) {
    const RigExposure& named = rig.Exposure(options.exposure);
    result.exposure_index = static_cast<int>(&named - rig.exposures.data());
  }
  const int exposure = result.exposure_index;
  // Each camera's registered model in the exposure, from a fresh registration or from the
  // registration.json of an earlier `skyreg register` (no detection, no solve).
  std::vector<Source> sources;
  std::vector<Image> images;
  int reference_camera = -1;
  Stopwatch clock;
  if (options.registration_path.empty()) {
    std::optional<Catalog> loaded;
    if (catalog == nullptr) {
      loaded = options.catalog_path.empty() ? LoadDefaultCatalog()
                                            : LoadCatalogCached(options.catalog_path);
      catalog = &*loaded;
    }
    RegisterOptions register_options = options.register_options;
    if (!options.reference_camera.empty()) {
      register_options.reference_camera = options.reference_camera;
    }
    images = ReadRigImages(rig);
    const RegistrationResult reg = RegisterImages(rig, images, *catalog, register_options);
    if (!reg.summary.success) result.reason = reg.summary.BriefReport();
    reference_camera = reg.reference_camera;
    for (size_t k = 0; k < reg.views.size(); ++k) {
      const RegisteredView& v = reg.views[k];
      if (v.exposure_index != exposure) continue;
      sources.push_back({v.camera, v.solved, v.solve.summary.reason, v.model, &images[k]});
    }
  } else {
    const std::string path = options.registration_path.string();
    const RegistrationRecord record = ReadRegistrationFile(options.registration_path, rig);
    if (!record.success) result.reason = path + ": " + record.message;
    const std::string reference =
        options.reference_camera.empty() ? record.reference_camera : options.reference_camera;
    reference_camera = static_cast<int>(&rig.Camera(reference) - rig.cameras.data());
    images.reserve(rig.cameras.size());  // sources point into it
    for (size_t c = 0; c < rig.cameras.size(); ++c) {
      const RegisteredViewRecord* v = record.View(static_cast<int>(c), exposure);
      if (v == nullptr) continue;  // the registration has no view of it (no image)
      if (v->solved) images.push_back(ReadRigImage(rig, rig.cameras[c], rig.exposures[exposure]));
      sources.push_back(
          {v->camera, v->solved, v->reason, v->model, v->solved ? &images.back() : nullptr});
    }
  }
  result.register_ms = clock.ElapsedMs();
  result.reference_camera = rig.cameras[reference_camera].name;
  // Nothing registered is a correct "no", like an image that does not solve.
  if (!result.reason.empty()) {
    result.nothing_registered = true;
    return result;
  }
  const Source* ref = nullptr;
  for (const Source& s : sources) {
    if (s.camera == result.reference_camera) ref = &s;
  }
  if (ref == nullptr || !ref->solved) {
    result.reason = "the reference camera \"" + result.reference_camera + "\" did not solve";
    return result;
  }
  std::vector<StackInput> inputs;
  for (const Source& s : sources) {
    if (!s.solved) {
      result.left_out.push_back({s.camera, s.reason});
      continue;
    }
    inputs.push_back({s.camera, s.image, s.model});
  }
  clock.Restart();
  result.stack = StackImages(inputs, ref->model, options.stack);
  result.stack_ms = clock.ElapsedMs();
  const StackOptions& so = options.stack;
  result.cards = {{"STACKMTH", std::string(StackMethodName(so.method)), "co-add method"},
                  {"RESAMPLE", std::string(ResampleKernelName(so.kernel)), "resampling kernel"},
                  {"NSTACK", static_cast<long long>(inputs.size()), "images co-added"},
                  {"REFCAM", ref->camera, "reference camera (output frame)"},
                  {"BKGSUB", so.subtract_background, "input backgrounds subtracted"},
                  {"FLUXCONS", so.conserve_flux, "flux conserved (Jacobian scaling)"}};
  for (size_t k = 0; k < result.stack.inputs.size(); ++k) {
    result.cards.push_back(
        {"STKIN" + std::to_string(k + 1), result.stack.inputs[k].name, "input camera"});
  }
  const RigExposure& rig_exposure = rig.exposures[exposure];
  const ObservedFrame frame(
      SiteOf(rig), UtcOf(rig_exposure), WeatherOf(rig), EarthOrientationOf(rig));
  result.wcs = FitTanSip(ref->model.intrinsics, ref->model.cam_from_enu, frame);
  double median = 0;
  RobustBackground(result.stack.stack, &median, &result.stack_noise_adu);
  result.stacked = true;
  return result;
}

std::filesystem::path StackWeightPath(const std::filesystem::path& stack_path) {
  std::filesystem::path weight_path(stack_path);
  weight_path.replace_extension(".weight.fits");
  return weight_path;
}

void AddStackFileRoles(const Rig& rig, const StackRigOptions& options,
                       const std::filesystem::path& stack_path, const std::string& out_what,
                       FileRoles& roles) {
  AddRigImageInputs(rig, roles);
  if (!options.registration_path.empty()) roles.AddInput(options.registration_path, "registration");
  if (!options.catalog_path.empty()) roles.AddInput(options.catalog_path, "catalogue");
  roles.AddOutput(stack_path, out_what);
  roles.AddOutput(StackWeightPath(stack_path), out_what + "'s weight map");
}

std::filesystem::path WriteStackFits(const StackRigResult& result,
                                     const std::filesystem::path& stack_path) {
  SKYREG_REQUIRE(result.stacked,
                 stack_path.string() << ": nothing was stacked (" << result.reason << ")");
  const std::filesystem::path weight_path = StackWeightPath(stack_path);
  OutputFile stack_file(stack_path);
  OutputFile weight_file(weight_path);
  const std::pair<OutputFile*, const Image*> files[] = {{&stack_file, &result.stack.stack},
                                                        {&weight_file, &result.stack.weight}};
  for (const auto& [file, image] : files) {
    WriteFitsF32(file->temporary(), *image, result.cards);
    AddWcsToFits(file->temporary().string(), file->temporary().string(), result.wcs);
  }
  stack_file.Commit();
  weight_file.Commit();
  return weight_path;
}

}  // namespace skyreg
