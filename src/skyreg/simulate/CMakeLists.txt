skyreg_add_library(simulate
  SRCS random.cc render.cc simulation_config.cc simulate_rig.cc simulation_io.cc
       scenarios.cc
  DEPS skyreg_util skyreg_catalog skyreg_sky skyreg_camera skyreg_rig skyreg_image skyreg_predict Eigen3::Eigen
       nlohmann_json::nlohmann_json)
skyreg_add_test(simulate_render_test SRCS render_test.cc DEPS skyreg_simulate)
skyreg_add_benchmark(render_benchmark SRCS render_benchmark.cc DEPS skyreg_simulate)
skyreg_add_test(simulate_test SRCS simulate_test.cc DEPS skyreg_simulate skyreg_testing TIMEOUT 120)
