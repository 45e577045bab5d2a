// The detect JSON (docs/detect-json.md) and overlay from known detections written by hand.
#include "skyreg/detect/detect_json.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "skyreg/detect/detect_overlay.h"
#include "skyreg/image/image_io.h"

namespace skyreg {
namespace {

DetectionResult TwoStarsAndAHotPixel() {
  DetectionResult all;
  all.summary.width = 200;
  all.summary.height = 120;
  all.summary.stars = 3;
  all.summary.candidates = 3;
  all.summary.psf_fwhm_px = 2.5;
  DetectedStar bright;
  bright.u_px = 50.25;
  bright.v_px = 40.5;
  bright.flux_adu = 9000.0;
  bright.snr = 120.0;
  bright.fwhm_px = 2.6;
  bright.theta_rad = std::acos(-1.0) / 6.0;  // 30 degrees
  bright.area_px = 31;
  bright.flags = kDetectSaturated | kDetectEdge;
  DetectedStar hot;
  hot.u_px = 10.0;
  hot.v_px = 11.0;
  hot.flux_adu = 5000.0;
  hot.flags = kDetectTooSharp;
  DetectedStar faint;
  faint.u_px = 150.0;
  faint.v_px = 90.75;
  faint.flux_adu = 300.0;
  faint.snr = 12.0;
  all.stars = {bright, hot, faint};
  return all;
}

TEST(DetectionJson, NamesAndContent) {
  EXPECT_EQ(ParseCentroidMethod("fit"), CentroidMethod::kGaussianFit);
  EXPECT_STREQ(CentroidMethodName(CentroidMethod::kWindowed), "windowed");
  EXPECT_THROW(ParseCentroidMethod("gauss"), InputError);
  EXPECT_EQ(DetectionFlagNames(kDetectBlended | kDetectExtended),
            (std::vector<std::string>{"blended", "extended"}));

  DetectionOptions options;
  options.max_stars = 0;
  const DetectionResult reported = ReportedStars(TwoStarsAndAHotPixel(), options);
  ASSERT_EQ(reported.stars.size(), 2u);  // the too-sharp one dropped
  const nlohmann::json j = DetectionToJson("frame.fits", options, reported);
  EXPECT_EQ(j["schema"], "skyreg.detect/1");
  EXPECT_EQ(j["image"], "frame.fits");
  EXPECT_EQ(j["width_px"], 200);
  EXPECT_EQ(j["height_px"], 120);
  EXPECT_EQ(j["options"]["centroid"], "auto");
  EXPECT_EQ(j["options"]["threshold_sigma"], 5.0);
  EXPECT_EQ(j["summary"]["stars"], 2);
  ASSERT_EQ(j["stars"].size(), 2u);
  const nlohmann::json& first = j["stars"][0];
  EXPECT_EQ(first["u_px"], 50.25);
  EXPECT_EQ(first["v_px"], 40.5);
  EXPECT_EQ(first["area_px"], 31);
  EXPECT_NEAR(first["theta_deg"].get<double>(), 30.0, 1e-12);  // radians -> degrees
  EXPECT_EQ(first["flags"], nlohmann::json({"saturated", "edge"}));
  EXPECT_EQ(j["stars"][1]["v_px"], 90.75);
  EXPECT_TRUE(j["stars"][1]["flags"].empty());

  // keep_rejected lists the hot pixel, max_stars cuts the list; nothing kept gives a message.
  options.keep_rejected = true;
  options.max_stars = 2;
  const DetectionResult two = ReportedStars(TwoStarsAndAHotPixel(), options);
  ASSERT_EQ(two.stars.size(), 2u);
  EXPECT_TRUE(two.stars[1].Has(kDetectTooSharp));
  DetectionResult only_hot = TwoStarsAndAHotPixel();
  only_hot.stars = {only_hot.stars[1]};
  const DetectionResult none = ReportedStars(only_hot, DetectionOptions{});
  EXPECT_TRUE(none.stars.empty());
  EXPECT_EQ(none.summary.stars, 0);
  EXPECT_NE(none.summary.message.find("rejected"), std::string::npos);
}

TEST(DetectionOverlay, WritesAPngOfTheImageSize) {
  const std::filesystem::path path = std::filesystem::temp_directory_path() /
                                     ("skyreg_detect_overlay_" + std::to_string(getpid()) + ".png");
  Image image(200, 120, 100.0f);
  image.at(50, 40) = 5000.0f;
  WriteDetectionOverlay(path, image, TwoStarsAndAHotPixel());
  std::ifstream in(path, std::ios::binary);
  char signature[8] = {0};
  in.read(signature, 8);
  EXPECT_EQ(std::string(signature, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  const Image back = ReadImage(path);  // decoded by libpng
  EXPECT_EQ(back.width, 200);
  EXPECT_EQ(back.height, 120);
  std::filesystem::remove(path);
  DetectionOverlayOptions bad;
  bad.numbered_stars = -1;
  EXPECT_THROW(WriteDetectionOverlay(path, image, TwoStarsAndAHotPixel(), bad), InputError);
}

}  // namespace
}  // namespace skyreg
