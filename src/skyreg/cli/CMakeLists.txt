# The `skyreg` program. Each subcommand is one <name>_command.cc; add it here and to main.cc.
# bench, experiment and index selftest are skyreg-eval's (eval/cli/), run by eval_forward.cc.
set(SKYREG_CLI_SOURCES
  main.cc
  version_command.cc
  solve_command.cc
  detect_command.cc
  catalog_command.cc
  sky_command.cc
  simulate_command.cc
  register_command.cc
  stack_command.cc
  index_command.cc
  batch_command.cc
  serve_command.cc
  night_command.cc
  eval_forward.cc
)
set(SKYREG_CLI_DEPS skyreg_util)
foreach(module ${SKYREG_MODULES})
  list(APPEND SKYREG_CLI_DEPS skyreg_${module})
endforeach()
list(APPEND SKYREG_CLI_DEPS skyreg_serve)  # `skyreg serve` (src/skyreg/serve, added after dropin)
add_executable(skyreg ${SKYREG_CLI_SOURCES})
target_link_libraries(skyreg PRIVATE ${SKYREG_CLI_DEPS} nlohmann_json::nlohmann_json)
target_include_directories(skyreg PRIVATE ${PROJECT_BINARY_DIR}/generated)  # skyreg/version.h
set_target_properties(skyreg PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# Detection on the real images of ../shared/data against astrometry.net's solutions (skips, exit
# 77, when the data or astropy is absent).
# The solve options' flags generated from solve/solve_options_table.h, and the strict checks.
skyreg_add_test(solve_option_flags_test SRCS solve_option_flags_test.cc DEPS skyreg_solve)

if(SKYREG_BUILD_TESTS)
  add_test(NAME RealImages.DetectionFindsTheBrightCatalogueStars
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/real_images_detect_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_SOURCE_DIR}/../shared/data/real)
  set_tests_properties(RealImages.DetectionFindsTheBrightCatalogueStars PROPERTIES
                       SKIP_RETURN_CODE 77 TIMEOUT 600)
  # Blind solves of the same images against astrometry.net's WCS (never wrong, a floor on the
  # number solved).
  add_test(NAME RealImages.BlindSolvesAgreeWithAstrometryNet
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/real_images_blind_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_SOURCE_DIR}/../shared/data/real)
  set_tests_properties(RealImages.BlindSolvesAgreeWithAstrometryNet PROPERTIES
                       SKIP_RETURN_CODE 77 TIMEOUT 900)
  # A real all-sky frame (Svalbard, circular fisheye, no projection given) solved from its site,
  # time and "pointing up", judged zone by zone to 5 deg elevation (issue 20 section 5). It is
  # also detection's regression test of a PSF estimate that ran away with aurora (detect.cc).
  add_test(NAME RealImages.AllSkyFrameSolvesToTheHorizon
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/real_allsky_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_SOURCE_DIR}/../shared/data/real)
  set_tests_properties(RealImages.AllSkyFrameSolvesToTheHorizon PROPERTIES
                       SKIP_RETURN_CODE 77 TIMEOUT 600)
  # Every subcommand on good input, checked against the simulator's truth, astropy or published
  # positions (one test per case), and a guard that every leaf subcommand of --help has a test.
  set(CLI_CASES_PY ${CMAKE_CURRENT_SOURCE_DIR}/cli_commands_test.py)
  set(CLI_CASES_DIR ${PROJECT_BINARY_DIR}/cli_commands_test)
  execute_process(COMMAND /usr/bin/python3 ${CLI_CASES_PY} --list
                  OUTPUT_VARIABLE CLI_CASES OUTPUT_STRIP_TRAILING_WHITESPACE)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CLI_CASES_PY})
  string(REPLACE "\n" ";" CLI_CASES "${CLI_CASES}")
  add_test(NAME CliCommands.Setup
           COMMAND /usr/bin/python3 ${CLI_CASES_PY} $<TARGET_FILE:skyreg> ${CLI_CASES_DIR} --setup)
  set_tests_properties(CliCommands.Setup PROPERTIES FIXTURES_SETUP CliCommands TIMEOUT 300
                       SKIP_RETURN_CODE 77)
  foreach(case ${CLI_CASES})
    add_test(NAME CliCommands.${case}
             COMMAND /usr/bin/python3 ${CLI_CASES_PY} $<TARGET_FILE:skyreg> ${CLI_CASES_DIR} --case ${case})
    set_tests_properties(CliCommands.${case} PROPERTIES FIXTURES_REQUIRED CliCommands TIMEOUT 300
                         SKIP_RETURN_CODE 77)
  endforeach()
  add_test(NAME CliCommands.EverySubcommandHasATest
           COMMAND /usr/bin/python3 ${CLI_CASES_PY} $<TARGET_FILE:skyreg> ${CLI_CASES_DIR} --check-coverage)
  # Every numeric option of every subcommand refuses inf, nan, 1e400, hex floats, trailing
  # junk and -1 for counts (issue 25 section 3).
  add_test(NAME CliCommands.EveryNumericOptionIsStrict
           COMMAND /usr/bin/python3 ${CLI_CASES_PY} $<TARGET_FILE:skyreg> ${CLI_CASES_DIR} --check-strict-numbers)
  # Left out of `make asan` (label no_sanitizer): ~600 process starts, 3 minutes there; the
  # option parser runs under the sanitizers in every other CLI test.
  set_tests_properties(CliCommands.EveryNumericOptionIsStrict PROPERTIES TIMEOUT 300 LABELS no_sanitizer)
  # A solve of a PNG (JPEG, TIFF) opens neither cfitsio nor cairo (docs/startup.md: ~7 ms of a
  # small blind solve): the dynamic loader's own record of what it loads (LD_DEBUG=files), which
  # must show the loads it does make (else the check could not fail).
  add_test(NAME Startup.SolvingAPngOpensNeitherCfitsioNorCairo
           COMMAND sh -c "d=$(mktemp -d) && \"$1\" simulate --scenario small-test --out \"$d\" >/dev/null && \
LD_DEBUG=files \"$1\" solve \"$d/small_e1.png\" --site 116.4075,39.904,50 --time 2016-12-07T15:09:29Z \
--pointing-azel 146.394,43.554,-24.338 --focal-mm 50 --pixel-um 9 --quiet >\"$d/log\" 2>&1; \
r=0; grep -E 'file=lib(cfitsio|cairo)' \"$d/log\" && r=1; grep -q 'file=libstdc' \"$d/log\" || { echo 'no LD_DEBUG record'; r=1; }; \
rm -rf \"$d\"; exit $r" sh $<TARGET_FILE:skyreg>)
  set_tests_properties(Startup.SolvingAPngOpensNeitherCfitsioNorCairo PROPERTIES TIMEOUT 120)
  # The README's worked example, run as written (a file it names must be made by it).
  add_test(NAME Docs.ReadmeWorkedExampleRuns
           COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/readme_examples_test.py
                   ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_BINARY_DIR})
  set_tests_properties(Docs.ReadmeWorkedExampleRuns PROPERTIES TIMEOUT 600)
endif()
