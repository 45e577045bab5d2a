skyreg_add_library(rig
  SRCS rig.cc
  DEPS skyreg_util skyreg_sky skyreg_camera nlohmann_json::nlohmann_json)
skyreg_add_test(rig_test SRCS rig_test.cc DEPS skyreg_rig)
