skyreg_add_library(batch
  SRCS batch.cc
  DEPS skyreg_night skyreg_register skyreg_solve skyreg_image skyreg_catalog skyreg_camera skyreg_util nlohmann_json::nlohmann_json Threads::Threads)
skyreg_add_test(batch_test SRCS batch_test.cc DEPS skyreg_batch)
