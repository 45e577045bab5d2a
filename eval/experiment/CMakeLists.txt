skyreg_add_library(experiment
  SRCS experiment.cc score.cc paper.cc paper_common.cc paper_fig5.cc paper_mount_figs.cc paper_fig8.cc
       paper_sweeps.cc paper_headline.cc
  DEPS skyreg_util skyreg_catalog skyreg_sky skyreg_camera skyreg_rig skyreg_detect skyreg_simulate
       skyreg_solve skyreg_register nlohmann_json::nlohmann_json)
target_include_directories(skyreg_experiment PUBLIC ${PROJECT_SOURCE_DIR})  # "eval/experiment/..."
skyreg_add_test(experiment_test SRCS experiment_test.cc DEPS skyreg_experiment)
# The report script `skyreg experiment paper` runs after writing summary.json.
target_compile_definitions(skyreg_experiment PRIVATE
  SKYREG_PAPER_REPORT_SCRIPT="${PROJECT_SOURCE_DIR}/tools/paper_report/paper_report.py")
# The quick paper report (skyreg experiment paper --frames 2) rendered in headless Chromium:
# every image must load (skips, exit 77, without chromium).
if(SKYREG_BUILD_TESTS)
  add_test(NAME PaperReport.QuickReportLoadsInChromium
           COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/paper_report/browser_test.py
                   $<TARGET_FILE:skyreg> ${CMAKE_CURRENT_BINARY_DIR}/paper_report_test)
  # Left out of `make asan` (label no_sanitizer): 3 of its 4 minutes there are headless Chromium.
  set_tests_properties(PaperReport.QuickReportLoadsInChromium PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900
                       LABELS no_sanitizer)
endif()
