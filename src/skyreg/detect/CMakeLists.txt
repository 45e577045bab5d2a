skyreg_add_library(detect
  SRCS background.cc column_pattern.cc detect.cc image_circle.cc measure.cc detect_json.cc detect_overlay.cc centroid_list.cc sky_mask.cc
  DEPS skyreg_util skyreg_image Ceres::ceres Eigen3::Eigen Threads::Threads
       nlohmann_json::nlohmann_json)
# Star fields with known truth: testing/synthetic_field.h (skyreg_testing).
skyreg_add_test(detect_test SRCS detect_test.cc background_test.cc detect_json_test.cc
  detect_paths_test.cc image_circle_test.cc column_pattern_test.cc
  DEPS skyreg_detect skyreg_testing skyreg_simulate)
