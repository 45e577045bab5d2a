// skyreg/camera/intrinsics_params.h: which intrinsics a calibrator solves for.
//
// A calibrator rarely frees all nine parameters of IntrinsicsLayout: a long lens needs only the
// focal length, a wide one adds the principal point and radial terms. IntrinsicsParamSet names
// such a selection and maps between a REDUCED parameter vector (the free values only, one Ceres
// parameter block) and the full array that ImgFromCam<T> takes:
//
//   reduced slot order: [f | fx, fy] [cx, cy] [k1 [k2 [k3]]] [p1, p2]
//
// "f" (single focal) is one value f = |fx|: fx = parity * f and fy = f * aspect, where parity
// and aspect = fy / |fx| are taken from the base intrinsics and held fixed. "fxfy" frees fx and
// fy separately (parity still fixed by the sign the solver starts from). Parameters that are not
// free keep the base value. Typical use in a Ceres cost functor:
//
//   T full[IntrinsicsLayout::kNumParams];
//   param_set.Expand(reduced, base_intrinsics, full);
//   ImgFromCam(full, point_in_cam, uv);
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "skyreg/camera/intrinsics.h"

namespace skyreg {

struct IntrinsicsParamSet {
  enum class Focal {
    kFixed,     // focal length not solved
    kSingle,    // one focal f (fx = parity f, fy = aspect f)
    kSeparate,  // fx and fy independently
  };
  Focal focal = Focal::kSingle;  // how the focal length is solved
  bool principal_point = false;  // solve cx, cy
  int radial_terms = 0;          // 0..3: solve k1 / k1,k2 / k1,k2,k3
  bool tangential = false;       // solve p1, p2

  // Parses a comma-separated list of tokens: "f" or "fxfy", "pp", "k1", "k2", "k3" (each k_n
  // requires the lower ones), "p" (p1 and p2); "none" or "" is the empty set. Throws InputError
  // naming `what` for an unknown or inconsistent token. Example: "f,pp,k1,k2".
  static IntrinsicsParamSet Parse(std::string_view spec, std::string_view what = "intrinsics");
  // The canonical token list, e.g. "f,pp,k1,k2" (Parse(ToString()) is the same set).
  std::string ToString() const;
  // Throws InputError unless 0 <= radial_terms <= 3.
  void Check() const;

  // Number of reduced slots.
  int NumFree() const;
  // For each reduced slot, the index in the full array it sets (a single focal maps to kFx;
  // Expand also sets kFy from it).
  std::vector<int> FullIndices() const;
  // For each reduced slot a short name: "f_px", "fx_px", "fy_px", "cx_px", "cy_px", "k1", ...
  std::vector<std::string> SlotNames() const;

  // Fills reduced (NumFree() values) from intrinsics.
  void Reduce(const Intrinsics& intrinsics, double* reduced) const;
  // Full parameter array from the reduced values and the base for everything held fixed.
  template <typename T>
  void Expand(const T* reduced, const Intrinsics& base, T* full) const;
  // Double convenience: base with the reduced values applied.
  Intrinsics Apply(const double* reduced, const Intrinsics& base) const;

  bool operator==(const IntrinsicsParamSet&) const = default;
};

template <typename T>
void IntrinsicsParamSet::Expand(const T* reduced, const Intrinsics& base, T* full) const {
  using L = IntrinsicsLayout;
  const auto base_params = base.Params();
  for (int i = 0; i < L::kNumParams; ++i) full[i] = T(base_params[i]);
  int slot = 0;
  if (focal == Focal::kSingle) {
    const double abs_fx = std::abs(base.fx);
    full[L::kFx] = T(static_cast<double>(base.Parity())) * reduced[slot];
    full[L::kFy] = reduced[slot] / T(abs_fx) * T(base.fy);  // exact when f is unchanged
    ++slot;
  } else if (focal == Focal::kSeparate) {
    full[L::kFx] = reduced[slot++];
    full[L::kFy] = reduced[slot++];
  }
  if (principal_point) {
    full[L::kCx] = reduced[slot++];
    full[L::kCy] = reduced[slot++];
  }
  for (int k = 0; k < radial_terms; ++k) full[L::kK1 + k] = reduced[slot++];
  if (tangential) {
    full[L::kP1] = reduced[slot++];
    full[L::kP2] = reduced[slot++];
  }
}

}  // namespace skyreg
