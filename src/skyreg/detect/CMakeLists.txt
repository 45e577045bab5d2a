skyreg_add_library(detect
  SRCS background.cc detect.cc measure.cc
  DEPS skyreg_util skyreg_image Ceres::ceres Eigen3::Eigen Threads::Threads)
# Star fields with known truth: testing/synthetic_field.h (skyreg_testing).
skyreg_add_test(detect_test SRCS detect_test.cc background_test.cc
  DEPS skyreg_detect skyreg_testing)
