skyreg_add_library(detect
  SRCS background.cc detect.cc measure.cc
  DEPS skyreg_util skyreg_image Ceres::ceres Threads::Threads)
# Star fields with known truth for the tests and the benchmark (not part of the tool).
skyreg_add_library(detect_testing SRCS synthetic_field.cc DEPS skyreg_image Eigen3::Eigen)
skyreg_add_test(detect_test SRCS detect_test.cc background_test.cc synthetic_field_test.cc
  DEPS skyreg_detect skyreg_detect_testing)
skyreg_add_benchmark(detect_benchmark SRCS detect_benchmark.cc
  DEPS skyreg_detect skyreg_detect_testing skyreg_image)
