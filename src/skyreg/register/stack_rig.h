// skyreg/register/stack_rig.h: stacking a rig (`skyreg stack`, Python's skyreg.stack).
//
// What: StackRig registers the rig's cameras (RegisterImages), or reads back the registration an
//   earlier `skyreg register` wrote (registration.json: no detection, no solve), takes the views
//   of one exposure, co-adds every solved camera's image in the reference camera's frame
//   (stack.h StackImages) and fits the reference camera's TAN-SIP WCS (calibrate/wcs.h
//   FitTanSip) at the exposure's instant. WriteStackFits writes the two FITS files.
// Reference camera: StackRigOptions::reference_camera, else (fresh) the registration's gauge
//   camera, which is RegisterOptions::reference_camera (empty: the first camera), or (from a
//   registration.json) the reference camera the file names.
// Expected failure is a value (stacked false, with a reason): nothing registered (the
//   registration did not succeed) or the reference camera not solved in the exposure. Bad
//   options, an unknown camera or exposure, an unreadable rig, image, catalogue or
//   registration.json (or one of another rig) throw InputError.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "skyreg/calibrate/wcs.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/image/image_io.h"
#include "skyreg/register/register.h"
#include "skyreg/register/stack.h"
#include "skyreg/rig/rig.h"

namespace skyreg {

struct StackRigOptions {
  StackOptions stack;
  // The camera whose frame the stack is in (empty: the registration's reference camera). For a
  // fresh registration it is also RegisterOptions::reference_camera (it replaces that field).
  std::string reference_camera;
  std::string exposure;  // the exposure stacked (empty: the first)
  // registration.json of an earlier `skyreg register` on the same rig: its registered cameras
  // are stacked, nothing is detected or solved (empty: register the rig now).
  std::filesystem::path registration_path;
  // The fresh registration's options (not used with registration_path).
  RegisterOptions register_options;
  // The fresh registration's catalogue when StackRig is given none (empty: the default,
  // LoadDefaultCatalog); it is loaded inside the registration's time.
  std::filesystem::path catalog_path;
  void Check() const;  // throws InputError naming the field
};

// A camera of the exposure that is not in the stack.
struct StackLeftOut {
  std::string camera;
  std::string reason;  // why its view did not solve
};

struct StackRigResult {
  bool stacked = false;
  // Why not, when not stacked: the registration's BriefReport() (or "<registration.json>:
  // <its message>") when nothing registered; "the reference camera \"<name>\" did not solve".
  std::string reason;
  bool nothing_registered = false;     // not stacked because the registration did not succeed
  std::string reference_camera;        // the stack's frame (set also when not stacked)
  int exposure_index = 0;              // into rig.exposures
  std::vector<StackLeftOut> left_out;  // views of the exposure not solved, in camera order
  StackResult stack;                   // when stacked; stack.inputs in camera order
  WcsSolution wcs;                     // the reference camera's TAN-SIP WCS, when stacked
  // The header cards of both files (STACKMTH, RESAMPLE, NSTACK, REFCAM, BKGSUB, FLUXCONS,
  // STKIN1..n), when stacked; the WCS is added by WriteStackFits.
  std::vector<FitsCard> cards;
  double stack_noise_adu = 0;  // 1.4826 MAD of the stack (stack.h RobustBackground)
  double register_ms = 0;      // registering (catalogue and images read), or reading it back
  double stack_ms = 0;         // StackImages
};

// Stacks one exposure of `rig` (see the header comment). `catalog` is the fresh registration's
// catalogue (nullptr: options.catalog_path or the default is loaded); unused with a
// registration_path. Image paths are the rig's (ReadRigImages).
StackRigResult StackRig(const Rig& rig,
                        const StackRigOptions& options,
                        const Catalog* catalog = nullptr);

// The weight map's path beside the stack's: STACK.fits -> STACK.weight.fits (the extension
// replaced).
std::filesystem::path StackWeightPath(const std::filesystem::path& stack_path);

// Adds the stack's files to `roles` (util/output_file.h), to be called before any work: the rig's
// images, the registration.json and the catalogue of `options` as inputs, `stack_path` and its
// weight map as outputs (named `out_what` and "<out_what>'s weight map" in messages). Throws
// InputError when an output is one of the inputs (the same file: symbolic and hard links
// resolved), is a directory, or its directory takes no new file. The CLI passes its command's
// roles (CommandFileRoles), a library caller (Python's skyreg.stack) a FileRoles of its own.
void AddStackFileRoles(const Rig& rig, const StackRigOptions& options,
                       const std::filesystem::path& stack_path, const std::string& out_what,
                       FileRoles& roles);

// Writes result.stack.stack to `stack_path` and result.stack.weight to StackWeightPath(
// stack_path), float32, each with result.cards and result.wcs. Each file is written whole or
// not at all (util/output_file.h); both are written to temporary files before either
// replaces its target. Returns the weight map's path. Throws InputError when the result was
// not stacked or a file cannot be written (naming the path).
std::filesystem::path WriteStackFits(const StackRigResult& result,
                                     const std::filesystem::path& stack_path);

}  // namespace skyreg
