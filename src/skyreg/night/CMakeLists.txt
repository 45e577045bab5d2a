skyreg_add_library(night
  SRCS night.cc night_io.cc sky_obstruction.cc
  DEPS skyreg_register skyreg_solve skyreg_identify skyreg_predict skyreg_detect skyreg_rig skyreg_sky skyreg_camera skyreg_catalog skyreg_image
       skyreg_util Eigen3::Eigen nlohmann_json::nlohmann_json)
skyreg_add_test(night_test SRCS night_test.cc DEPS skyreg_night skyreg_simulate skyreg_testing)
