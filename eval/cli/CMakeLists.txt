# skyreg-eval, the evaluation program, built next to skyreg (PROJECT_BINARY_DIR), where
# `skyreg bench|experiment|index selftest` look for it (src/skyreg/cli/eval_forward.h).
add_executable(skyreg-eval
  main.cc
  bench_detect_command.cc
  bench_solve_command.cc
  bench_blind_command.cc
  bench_wide_command.cc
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

# Layout.ProductLinksNoEvaluationCode is declared in the top-level CMakeLists.txt, after the
# Python module (which a sanitizer build does not have).
