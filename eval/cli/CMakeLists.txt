# skyreg-eval, the evaluation program, built next to skyreg (PROJECT_BINARY_DIR), where
# `skyreg bench|experiment|index selftest` look for it (src/skyreg/cli/eval_forward.h).
add_executable(skyreg-eval
  main.cc
  bench_detect_command.cc
  bench_solve_command.cc
  bench_blind_command.cc
  experiment_command.cc
  index_selftest_command.cc
)
set(SKYREG_EVAL_DEPS skyreg_util)
foreach(module ${SKYREG_MODULES})
  list(APPEND SKYREG_EVAL_DEPS skyreg_${module})
endforeach()
target_link_libraries(skyreg-eval PRIVATE ${SKYREG_EVAL_DEPS} skyreg_experiment skyreg_bench
                      skyreg_testing nlohmann_json::nlohmann_json)
set_target_properties(skyreg-eval PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# The product links no evaluation code: no symbol of skyreg::bench, skyreg::experiment or
# skyreg::testing in the skyreg program or the Python module (nm; issue 23 section 4).
if(SKYREG_BUILD_TESTS)
  add_test(NAME Layout.ProductLinksNoEvaluationCode
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/product_links_no_eval_test.py
                   $<TARGET_FILE:skyreg> $<TARGET_FILE:skyreg-eval> $<TARGET_FILE:skyreg_python>)
  set_tests_properties(Layout.ProductLinksNoEvaluationCode PROPERTIES TIMEOUT 60)
endif()
