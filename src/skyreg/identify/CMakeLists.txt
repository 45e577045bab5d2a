find_package(nanoflann REQUIRED)
skyreg_add_library(identify
  SRCS identify.cc hypothesis.cc quad_source.cc verify.cc refit.cc quad.cc wahba.cc chance.cc
  DEPS skyreg_util skyreg_camera Eigen3::Eigen Ceres::ceres nanoflann::nanoflann)
skyreg_add_test(identify_test
  SRCS identify_test.cc quad_test.cc wahba_test.cc chance_test.cc quad_source_test.cc verify_test.cc
       refit_test.cc
  DEPS skyreg_identify skyreg_testing)
skyreg_add_benchmark(identify_benchmark SRCS identify_benchmark.cc DEPS skyreg_identify skyreg_testing)
