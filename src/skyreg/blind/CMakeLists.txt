find_package(nanoflann REQUIRED)
skyreg_add_library(blind
  SRCS pattern_index.cc pattern_source.cc blind.cc
  DEPS skyreg_util skyreg_catalog skyreg_identify skyreg_camera Eigen3::Eigen nanoflann::nanoflann)
skyreg_add_test(blind_test
  SRCS pattern_index_test.cc blind_test.cc
  DEPS skyreg_blind skyreg_testing)
skyreg_add_benchmark(blind_benchmark SRCS blind_benchmark.cc DEPS skyreg_blind skyreg_testing)
