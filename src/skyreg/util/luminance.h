// skyreg/util/luminance.h: the one colour-to-luminance conversion (every colour image reader
// and the Python module's numpy arrays). Rec. 709 weights (ITU-R BT.709: Y = 0.2126 R +
// 0.7152 G + 0.0722 B), applied to the values as stored: no gamma is undone, since star
// detection only needs a monotone brightness.
#pragma once

namespace skyreg {

inline constexpr float kLuminanceWeights[3] = {0.2126f, 0.7152f, 0.0722f};

// Luminance of one (R, G, B) sample, in the samples' own units.
inline constexpr float Luminance(float r, float g, float b) {
  return kLuminanceWeights[0] * r + kLuminanceWeights[1] * g + kLuminanceWeights[2] * b;
}

}  // namespace skyreg
