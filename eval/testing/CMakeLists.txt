# Test support (issue 14): synthetic ground truth per module (*_synthetic.h, synthetic_field)
# and the helpers every module's tests share (test_util.h, matchers.h). Linked by tests and
# benchmarks only -- and by eval/bench/, the peer-comparison harness of `skyreg bench` -- never
# by a production module, the skyreg program or the Python module (ARCHITECTURE.md).
skyreg_add_library(testing
  SRCS synthetic_field.cc test_util.cc
  DEPS skyreg_util skyreg_catalog skyreg_image Eigen3::Eigen)
target_include_directories(skyreg_testing PUBLIC ${PROJECT_SOURCE_DIR})  # "eval/testing/..."
skyreg_add_test(testing_test SRCS synthetic_field_test.cc test_util_test.cc
  DEPS skyreg_testing skyreg_camera)
