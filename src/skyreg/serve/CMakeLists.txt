# skyreg serve (issue 22 section 3; docs/serve.md): nova.astrometry.net's API on skyreg's
# solver. The library: the job store on disk, the worker queue and the HTTP handlers
# (cpp-httplib, Debian's libcpp-httplib-dev); solves go through dropin's solve-field flow.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
skyreg_add_library(serve
  SRCS job_products.cc job_store.cc multipart_stream.cc nova_server.cc session_store.cc web_page.cc
  DEPS skyreg_dropin skyreg_solve skyreg_catalog skyreg_util nlohmann_json::nlohmann_json)
target_link_libraries(skyreg_serve PRIVATE PkgConfig::HTTPLIB PkgConfig::XXHASH Threads::Threads)

skyreg_add_test(session_store_test SRCS session_store_test.cc DEPS skyreg_serve skyreg_util)
skyreg_add_test(multipart_stream_test SRCS multipart_stream_test.cc DEPS skyreg_serve)

if(SKYREG_BUILD_TESTS)
  # astroquery's AstrometryNet (Debian python3-astroquery) against `skyreg serve` on a free
  # port: a simulated frame's calibration vs the simulator's truth (astropy), a non-image
  # upload, a restart, a hostile file name (skips, 77, without astroquery).
  add_test(NAME Serve.AstroqueryAgainstSkyregServe
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/serve_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_BINARY_DIR}/serve_test)
  set_tests_properties(Serve.AstroqueryAgainstSkyregServe PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
  # The page at `/` in headless Chromium (DevTools protocol over a pipe): the small-test frame
  # dropped on it solves, its centre vs the simulator's truth, its picture and links (skips, 77,
  # without chromium).
  add_test(NAME Serve.PageDropInChromium
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/serve_page_test.py
                   $<TARGET_FILE:skyreg> ${PROJECT_BINARY_DIR}/serve_page_test)
  set_tests_properties(Serve.PageDropInChromium PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()
