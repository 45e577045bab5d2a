skyreg_add_library(calibrate
  SRCS calibrate.cc calibrate_internal.cc calibrate_report.cc
  DEPS skyreg_util skyreg_camera skyreg_sky Eigen3::Eigen Ceres::ceres)
skyreg_add_test(calibrate_test SRCS calibrate_test.cc DEPS skyreg_calibrate)
skyreg_add_test(calibrate_honesty_test SRCS calibrate_honesty_test.cc DEPS skyreg_calibrate)
