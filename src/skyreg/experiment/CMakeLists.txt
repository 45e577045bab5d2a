skyreg_add_library(experiment
  SRCS experiment.cc score.cc
  DEPS skyreg_util skyreg_catalog skyreg_sky skyreg_camera skyreg_rig skyreg_detect skyreg_simulate
       skyreg_solve nlohmann_json::nlohmann_json)
skyreg_add_test(experiment_test SRCS experiment_test.cc DEPS skyreg_experiment)
