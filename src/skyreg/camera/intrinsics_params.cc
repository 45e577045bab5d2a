#include "skyreg/camera/intrinsics_params.h"

#include "skyreg/util/error.h"
#include "skyreg/util/strings.h"

namespace skyreg {

IntrinsicsParamSet IntrinsicsParamSet::Parse(std::string_view spec, std::string_view what) {
  IntrinsicsParamSet set;
  set.focal = Focal::kFixed;
  const std::string_view trimmed = Trim(spec);
  if (trimmed.empty() || trimmed == "none") return set;
  bool seen_k[3] = {false, false, false};
  bool seen_focal = false;
  for (const std::string& raw : Split(trimmed, ',')) {
    const std::string_view token = Trim(raw);
    if (token == "f" || token == "fxfy") {
      SKYREG_REQUIRE(!seen_focal,
                     what << ": give only one of \"f\" and \"fxfy\" in \"" << spec << "\"");
      seen_focal = true;
      set.focal = token == "f" ? Focal::kSingle : Focal::kSeparate;
    } else if (token == "pp") {
      set.principal_point = true;
    } else if (token == "k1" || token == "k2" || token == "k3") {
      seen_k[token[1] - '1'] = true;
    } else if (token == "p") {
      set.tangential = true;
    } else {
      SKYREG_REQUIRE(false,
                     what << ": unknown intrinsics parameter \"" << token << "\" in \"" << spec
                          << "\" (expected f, fxfy, pp, k1, k2, k3, p or none)");
    }
  }
  for (int k = 0; k < 3; ++k) {
    if (!seen_k[k]) continue;
    for (int lower = 0; lower < k; ++lower) {
      SKYREG_REQUIRE(
          seen_k[lower],
          what << ": k" << (k + 1) << " requires k" << (lower + 1) << " in \"" << spec << "\"");
    }
    set.radial_terms = k + 1;
  }
  return set;
}

std::string IntrinsicsParamSet::ToString() const {
  std::vector<std::string> tokens;
  if (focal == Focal::kSingle) tokens.push_back("f");
  if (focal == Focal::kSeparate) tokens.push_back("fxfy");
  if (principal_point) tokens.push_back("pp");
  static const char* const kRadialTokens[3] = {"k1", "k2", "k3"};
  for (int k = 0; k < radial_terms; ++k) tokens.push_back(kRadialTokens[k]);
  if (tangential) tokens.push_back("p");
  if (tokens.empty()) return "none";
  std::string text = tokens[0];
  for (size_t i = 1; i < tokens.size(); ++i) text += "," + tokens[i];
  return text;
}

void IntrinsicsParamSet::Check() const {
  SKYREG_REQUIRE(radial_terms >= 0 && radial_terms <= 3,
                 "intrinsics parameter set: radial_terms must be 0..3, got " << radial_terms);
}

int IntrinsicsParamSet::NumFree() const { return static_cast<int>(FullIndices().size()); }

std::vector<int> IntrinsicsParamSet::FullIndices() const {
  using L = IntrinsicsLayout;
  Check();
  std::vector<int> indices;
  if (focal == Focal::kSingle) indices.push_back(L::kFx);
  if (focal == Focal::kSeparate) indices.insert(indices.end(), {L::kFx, L::kFy});
  if (principal_point) indices.insert(indices.end(), {L::kCx, L::kCy});
  for (int k = 0; k < radial_terms; ++k) indices.push_back(L::kK1 + k);
  if (tangential) indices.insert(indices.end(), {L::kP1, L::kP2});
  return indices;
}

std::vector<std::string> IntrinsicsParamSet::SlotNames() const {
  std::vector<std::string> names;
  for (int index : FullIndices()) names.push_back(IntrinsicsLayout::kNames[index]);
  if (focal == Focal::kSingle) names[0] = "f_px";
  return names;
}

void IntrinsicsParamSet::Reduce(const Intrinsics& intrinsics, double* reduced) const {
  const auto full = intrinsics.Params();
  const std::vector<int> indices = FullIndices();
  for (size_t slot = 0; slot < indices.size(); ++slot) reduced[slot] = full[indices[slot]];
  if (focal == Focal::kSingle) reduced[0] = std::abs(intrinsics.fx);
}

Intrinsics IntrinsicsParamSet::Apply(const double* reduced, const Intrinsics& base) const {
  double full[IntrinsicsLayout::kNumParams];
  Expand(reduced, base, full);
  Intrinsics result = base;
  result.SetParams(full);
  return result;
}

}  // namespace skyreg
