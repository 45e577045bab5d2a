# The benchmark harness (issue 14): peer runners (solve-field, SEP), truth grids, astropy
# scoring, and the `skyreg bench solve|register|blind|wide|detect` runs (solve_bench.h,
# register_bench.h, blind_bench.h, wide_bench.h, detect_bench.h: options -> result); every
# eval/cli/bench_*_command.cc only parses and prints.
skyreg_add_library(bench
  SRCS peer.cc score.cc wcs_check.cc blind_bench.cc blind_selftest.cc floor_pass.cc
       solve_bench.cc register_bench.cc wide_bench.cc detect_bench.cc
  DEPS skyreg_util skyreg_catalog skyreg_sky skyreg_camera skyreg_rig skyreg_image skyreg_simulate
       skyreg_blind skyreg_solve skyreg_register nlohmann_json::nlohmann_json Eigen3::Eigen
       skyreg_testing)  # synthetic fields and star lists (testing/), for bench detect and blind
# The astropy scoring scripts are run from the source tree's tools/ (wcs_check.cc).
target_compile_definitions(skyreg_bench PRIVATE SKYREG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_include_directories(skyreg_bench PUBLIC ${PROJECT_SOURCE_DIR})  # "eval/bench/..."
skyreg_add_test(bench_test SRCS score_test.cc peer_test.cc floor_pass_test.cc DEPS skyreg_bench skyreg_calibrate)
# `skyreg bench blind` on two simulated frames without the peer: table shape and verdicts
# against the simulator's truth, no timing (skips, exit 77, without astropy).
if(SKYREG_BUILD_TESTS)
  add_test(NAME Bench.BlindSmokeTwoSimulatedFrames
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/bench_blind_smoke_test.py
                   $<TARGET_FILE:skyreg>)
  set_tests_properties(Bench.BlindSmokeTwoSimulatedFrames PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
  # `skyreg bench wide` on the diagonal fisheye and the meteor camera without the peer: both WCS against the truth.
  add_test(NAME Bench.WideSmokeDiagonalFisheye
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/bench_wide_smoke_test.py
                   $<TARGET_FILE:skyreg>)
  set_tests_properties(Bench.WideSmokeDiagonalFisheye PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
