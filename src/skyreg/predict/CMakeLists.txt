skyreg_add_library(predict
  SRCS predicted_map.cc sky_frame.cc
  DEPS skyreg_util skyreg_catalog skyreg_sky skyreg_camera Eigen3::Eigen)
skyreg_add_test(predicted_map_test SRCS predicted_map_test.cc DEPS skyreg_predict skyreg_testing)
skyreg_add_benchmark(predicted_map_benchmark SRCS predicted_map_benchmark.cc DEPS skyreg_predict)
