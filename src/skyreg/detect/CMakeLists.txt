# synthetic_field.cc renders star fields with known truth (skyreg::testing): used by the tests
# and by `skyreg bench detect`, so it lives in the library.
skyreg_add_library(detect
  SRCS background.cc detect.cc measure.cc synthetic_field.cc
  DEPS skyreg_util skyreg_image Ceres::ceres Eigen3::Eigen Threads::Threads)
skyreg_add_test(detect_test SRCS detect_test.cc background_test.cc synthetic_field_test.cc
  DEPS skyreg_detect)
