// Fuzz target for the rig file reader (rig/rig.h ReadRigFile: JSON, then validation), and the
// solve hints of every camera and exposure of a rig that validates.
#include <cstdint>

#include "eval/fuzz/fuzz_input.h"
#include "skyreg/rig/rig.h"
#include "skyreg/solve/hints.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace skyreg;
  const auto path = fuzz::WriteInput(data, size, ".json");
  fuzz::Guarded([&] {
    const Rig rig = ReadRigFile(path);
    for (const RigCamera& camera : rig.cameras) {
      for (const RigExposure& exposure : rig.exposures) {
        fuzz::Guarded([&] { HintsFromRig(rig, camera, exposure); });
      }
    }
  });
  return 0;
}
