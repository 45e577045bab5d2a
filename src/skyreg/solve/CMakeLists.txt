skyreg_add_library(solve
  SRCS blind_source.cc field.cc hint_values.cc hinted_source.cc hints.cc refine.cc solve.cc solve_file.cc
       solve_json.cc solve_options_table.cc solve_overlay.cc
  DEPS skyreg_util skyreg_catalog skyreg_sky skyreg_camera skyreg_rig skyreg_image skyreg_detect
       skyreg_predict skyreg_identify skyreg_blind skyreg_calibrate nlohmann_json::nlohmann_json)
skyreg_add_test(solve_test SRCS solve_test.cc DEPS skyreg_solve skyreg_simulate skyreg_rig)
skyreg_add_test(solve_options_table_test SRCS solve_options_table_test.cc DEPS skyreg_solve)
skyreg_add_test(hint_values_test SRCS hint_values_test.cc DEPS skyreg_solve)
