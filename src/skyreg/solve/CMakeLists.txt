skyreg_add_library(solve
  SRCS blind_source.cc field.cc hint_values.cc hinted_source.cc hints.cc hints_fits.cc refine.cc
       sky_maps.cc solve.cc catalog_depth.cc solve_file.cc solve_json.cc solve_options_table.cc
       solve_overlay.cc sub_image.cc
  DEPS skyreg_util skyreg_catalog skyreg_sky skyreg_camera skyreg_rig skyreg_image skyreg_detect
       skyreg_predict skyreg_identify skyreg_blind skyreg_calibrate nlohmann_json::nlohmann_json)
skyreg_add_test(solve_test SRCS solve_test.cc DEPS skyreg_solve skyreg_simulate skyreg_rig skyreg_testing)
skyreg_add_test(solve_wide_test SRCS solve_wide_test.cc DEPS skyreg_solve skyreg_simulate skyreg_rig skyreg_testing)
skyreg_add_test(star_tracker_test SRCS star_tracker_test.cc DEPS skyreg_solve skyreg_simulate skyreg_rig skyreg_testing)
skyreg_add_test(solve_options_table_test SRCS solve_options_table_test.cc DEPS skyreg_solve)
skyreg_add_test(hint_values_test SRCS hint_values_test.cc DEPS skyreg_solve)
skyreg_add_test(hints_fits_test SRCS hints_fits_test.cc DEPS skyreg_solve)
skyreg_add_test(sky_maps_test SRCS sky_maps_test.cc DEPS skyreg_solve)
skyreg_add_test(sub_image_test SRCS sub_image_test.cc DEPS skyreg_solve)
skyreg_add_test(catalog_depth_test SRCS catalog_depth_test.cc DEPS skyreg_solve skyreg_testing)
if(SKYREG_BUILD_TESTS)
  # A header card that cannot be read drops its hint with a warning and the frame still solves
  # (the small-test frame against the simulator's truth; legacy times against astropy.time).
  add_test(NAME HeaderHints.UnreadableCardsAreWarningsAndTheFrameSolves
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/header_hints_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_BINARY_DIR}/header_hints_test)
  set_tests_properties(HeaderHints.UnreadableCardsAreWarningsAndTheFrameSolves PROPERTIES
                       SKIP_RETURN_CODE 77 TIMEOUT 300)
  # The wide-field products (--maps, the JSON's OpenCV vectors, the overlay's horizon) of a
  # simulated all-sky and meteor camera against the simulator's truth, astropy and OpenCV.
  add_test(NAME SkyProducts.MapsOpenCvAndHorizonMatchTheTruth
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sky_products_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_BINARY_DIR}/sky_products_test)
  set_tests_properties(SkyProducts.MapsOpenCvAndHorizonMatchTheTruth PROPERTIES
                       SKIP_RETURN_CODE 77 TIMEOUT 600)
  # A 0.85 deg field on a sky deeper than the default catalogue: the shortfall said, then the
  # deeper catalogue taken by itself and the frame solved against the simulator's truth.
  add_test(NAME NarrowField.TakesADeeperCatalogueAndSolvesToTheTruth
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/narrow_field_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_BINARY_DIR}/narrow_field_test)
  set_tests_properties(NarrowField.TakesADeeperCatalogueAndSolvesToTheTruth PROPERTIES
                       SKIP_RETURN_CODE 77 TIMEOUT 300
                       ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
  # The sky mask (detect/sky_mask.h): house lights in a sector of an all-sky frame, masked
  # from the detections and the fit; CLI and Python; bad masks refused.
  add_test(NAME SkyMask.MaskedSectorNeitherDetectedNorFitted
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sky_mask_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_BINARY_DIR}/sky_mask_test)
  set_tests_properties(SkyMask.MaskedSectorNeitherDetectedNorFitted PROPERTIES
                       TIMEOUT 300 ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
  # Peak RSS of a 24 Mpx blind solve against a small one's: the image's pages are handed back
  # before the pattern index is read (issue 24 section 2). Not under the sanitizers (their
  # shadow memory is the figure there).
  add_test(NAME PeakRss.BlindSolveDoesNotHoldTheImageAndTheIndexTogether
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/peak_rss_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_BINARY_DIR}/peak_rss_test)
  set_tests_properties(PeakRss.BlindSolveDoesNotHoldTheImageAndTheIndexTogether PROPERTIES
                       TIMEOUT 300 LABELS no_sanitizer)
endif()
