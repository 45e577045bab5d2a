// skyreg/detect/detect_json.h: a detection as the `skyreg.detect/1` JSON document
// (docs/detect-json.md), and the names used in it and on the command line.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "skyreg/detect/detect.h"

namespace skyreg {

// "windowed", "fit", "auto".
const char* CentroidMethodName(CentroidMethod method);
// The inverse; throws InputError naming the accepted names for anything else.
CentroidMethod ParseCentroidMethod(const std::string& name);

// The names of the set DetectionFlag bits, in bit order ("saturated", "blended", "edge",
// "too_sharp", "fit_failed", "extended").
std::vector<std::string> DetectionFlagNames(uint32_t flags);

// The `image_circle` object of the detect JSON (docs/detect-json.md): found with the circle, or
// not found with why; null when the search was not run.
nlohmann::json ImageCircleToJson(const DetectionResult& result);

// The stars a caller reports from a detection made with keep_rejected = true and max_stars = 0
// (as `skyreg detect` does, so that its overlay can show the rejects): too-sharp and extended
// candidates are dropped unless options.keep_rejected, then at most options.max_stars kept
// (0 = all); the summary's star count and message follow.
DetectionResult ReportedStars(const DetectionResult& all, const DetectionOptions& options);

// The document of docs/detect-json.md: schema, image, size, the options that shape the list,
// the summary and every star of `result` (in its order). Angles in degrees.
nlohmann::json DetectionToJson(const std::string& image_path, const DetectionOptions& options,
                               const DetectionResult& result);

}  // namespace skyreg
