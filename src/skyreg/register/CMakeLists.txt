skyreg_add_library(register
  SRCS pixel_map.cc joint.cc register.cc register_io.cc stack.cc stack_rig.cc
  DEPS skyreg_util skyreg_catalog skyreg_sky skyreg_camera skyreg_rig skyreg_image skyreg_solve
       skyreg_calibrate Eigen3::Eigen Ceres::ceres nlohmann_json::nlohmann_json)
skyreg_add_test(pixel_map_test SRCS pixel_map_test.cc DEPS skyreg_register)
skyreg_add_test(register_test SRCS register_test.cc DEPS skyreg_register skyreg_simulate skyreg_testing)
skyreg_add_test(stack_test SRCS stack_test.cc DEPS skyreg_register skyreg_simulate skyreg_detect skyreg_testing)
skyreg_add_benchmark(register_benchmark SRCS register_benchmark.cc DEPS skyreg_register skyreg_simulate)
skyreg_add_test(joint_test SRCS joint_test.cc DEPS skyreg_register skyreg_testing)
skyreg_add_benchmark(register_scaling_benchmark SRCS register_scaling_benchmark.cc DEPS skyreg_register skyreg_testing)
