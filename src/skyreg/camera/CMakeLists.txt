skyreg_add_library(camera
  SRCS intrinsics.cc intrinsics_params.cc opencv_model.cc pointing.cc
  DEPS skyreg_util Eigen3::Eigen)
skyreg_add_test(camera_test SRCS camera_test.cc DEPS skyreg_camera Ceres::ceres)
skyreg_add_test(pointing_test SRCS pointing_test.cc DEPS skyreg_camera)
skyreg_add_test(fisheye_test SRCS fisheye_test.cc DEPS skyreg_camera Ceres::ceres PkgConfig::WCSLIB)
