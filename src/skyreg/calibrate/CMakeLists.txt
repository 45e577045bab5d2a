skyreg_add_library(calibrate
  SRCS calibrate.cc camera_fit.cc projection_choice.cc reprojection_problem.cc calibrate_report.cc sky_direction.cc
       wcs_fit.cc wcs_io.cc
  DEPS skyreg_util skyreg_camera skyreg_sky Eigen3::Eigen Ceres::ceres)
# The C libraries are private: their headers appear only in wcs_io.cc. cfitsio is opened on
# first use (util/cfitsio_api.h): headers only.
target_link_libraries(skyreg_calibrate PRIVATE PkgConfig::WCSLIB skyreg_cfitsio_headers)
skyreg_add_test(calibrate_test SRCS calibrate_test.cc DEPS skyreg_calibrate skyreg_testing)
skyreg_add_test(calibrate_honesty_test SRCS calibrate_honesty_test.cc DEPS skyreg_calibrate skyreg_testing)
# wcs_test writes a reference .wcs file with cfitsio itself (linked directly).
skyreg_add_test(wcs_test SRCS wcs_test.cc
  DEPS skyreg_calibrate skyreg_image skyreg_simulate skyreg_rig skyreg_testing PkgConfig::CFITSIO
       PkgConfig::WCSLIB)
skyreg_add_benchmark(calibrate_benchmark SRCS calibrate_benchmark.cc DEPS skyreg_calibrate skyreg_testing)
skyreg_add_test(camera_fit_test SRCS camera_fit_test.cc DEPS skyreg_calibrate skyreg_testing)
skyreg_add_test(fisheye_fit_test SRCS fisheye_fit_test.cc DEPS skyreg_calibrate skyreg_simulate skyreg_testing)
