# The `skyreg` program. Each subcommand is one <name>_command.cc; add it here and to main.cc.
set(SKYREG_CLI_SOURCES
  main.cc
  version_command.cc
  solve_command.cc
  detect_command.cc
  bench_detect_command.cc
  bench_solve_command.cc
  catalog_command.cc
  sky_command.cc
  simulate_command.cc
  register_command.cc
  stack_command.cc
  experiment_command.cc
)
set(SKYREG_CLI_DEPS skyreg_util)
foreach(module ${SKYREG_MODULES})
  if(TARGET skyreg_${module})
    list(APPEND SKYREG_CLI_DEPS skyreg_${module})
  endif()
endforeach()
add_executable(skyreg ${SKYREG_CLI_SOURCES})
target_link_libraries(skyreg PRIVATE ${SKYREG_CLI_DEPS} nlohmann_json::nlohmann_json)
target_compile_definitions(skyreg PRIVATE SKYREG_VERSION="${PROJECT_VERSION}")
set_target_properties(skyreg PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
