# Drop-in programs for software that calls ASTAP or astrometry.net (issue 22; docs/dropin.md):
# the library (argument parsing into SolveFile options, the .ini / wcsinfo / table writers) and
# the programs, built at the top of the build directory as build/astap_cli, build/solve-field
# and build/wcsinfo.
skyreg_add_library(dropin
  SRCS astap.cc astap_solution.cc text_output.cc wcs_sky.cc wcs_info.cc star_table.cc solve_field.cc
  DEPS skyreg_solve skyreg_calibrate skyreg_image skyreg_catalog skyreg_util Eigen3::Eigen)
target_link_libraries(skyreg_dropin PRIVATE PkgConfig::WCSLIB skyreg_cfitsio_headers)
target_include_directories(skyreg_dropin PRIVATE ${PROJECT_BINARY_DIR}/generated)  # skyreg/version.h

add_executable(astap_cli astap_main.cc)
target_link_libraries(astap_cli PRIVATE skyreg_dropin)
set_target_properties(astap_cli PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
add_executable(solve-field solve_field_main.cc)
target_link_libraries(solve-field PRIVATE skyreg_dropin)
target_include_directories(solve-field PRIVATE ${PROJECT_BINARY_DIR}/generated)  # skyreg/version.h
add_executable(wcsinfo wcsinfo_main.cc)
target_link_libraries(wcsinfo PRIVATE skyreg_dropin)
set_target_properties(solve-field wcsinfo PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

if(SKYREG_BUILD_TESTS)
  # ASTAP's command lines as N.I.N.A. and StellarSolver pass them, on a simulated frame; the
  # .ini checked with astropy against the simulator's truth; the exit codes of ASTAP.
  add_test(NAME Dropin.AstapCli
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/astap_cli_test.py
                   $<TARGET_FILE:astap_cli> $<TARGET_FILE:skyreg> ${PROJECT_BINARY_DIR}/dropin_test)
  set_tests_properties(Dropin.AstapCli PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
  # solve-field and wcsinfo with StellarSolver's and Siril's argument lists, images and .xyls
  # star lists; the .wcs against the simulator's truth, wcsinfo's figures against astropy.wcs,
  # the .corr's identifications against the simulator's catalogue indices.
  add_test(NAME Dropin.SolveFieldAndWcsinfo
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/solve_field_test.py
                   $<TARGET_FILE:solve-field> $<TARGET_FILE:wcsinfo> $<TARGET_FILE:skyreg>
                   ${PROJECT_BINARY_DIR}/dropin_solve_field_test)
  set_tests_properties(Dropin.SolveFieldAndWcsinfo PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()

# The real client: Debian's StellarSolver 2.4 (libstellarsolver-dev, in tools/install_deps.sh's set)
# solving through astap_cli and through solve-field + wcsinfo. Without the library (or in a
# sanitizer build) the test is reported as skipped.
find_package(Qt5 QUIET COMPONENTS Core)
# The library and its header, not its CMake package: that package's link interface names
# libgsl.so (the -dev symlink), which libstellarsolver-dev does not pull in; the shared library
# itself carries its dependencies.
find_library(SKYREG_STELLARSOLVER_LIBRARY stellarsolver)
find_path(SKYREG_STELLARSOLVER_INCLUDE libstellarsolver/stellarsolver.h)
# Not in a sanitizer build: Qt and StellarSolver are not instrumented (their leaks at exit would
# fail LeakSanitizer, not skyreg).
if(Qt5_FOUND AND SKYREG_STELLARSOLVER_LIBRARY AND SKYREG_STELLARSOLVER_INCLUDE AND NOT SKYREG_SANITIZE)
  add_executable(stellarsolver_harness stellarsolver_harness.cc)
  target_include_directories(stellarsolver_harness PRIVATE ${SKYREG_STELLARSOLVER_INCLUDE}
                             ${SKYREG_STELLARSOLVER_INCLUDE}/libstellarsolver)
  target_link_libraries(stellarsolver_harness PRIVATE ${SKYREG_STELLARSOLVER_LIBRARY} Qt5::Core
                        skyreg_image skyreg_cfitsio_headers)
  set(SKYREG_STELLARSOLVER_HARNESS $<TARGET_FILE:stellarsolver_harness>)
else()
  set(SKYREG_STELLARSOLVER_HARNESS none)
endif()
if(SKYREG_BUILD_TESTS)
  add_test(NAME Dropin.StellarSolverSolvesThroughTheDropins
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/stellarsolver_test.py
                   ${SKYREG_STELLARSOLVER_HARNESS} ${PROJECT_BINARY_DIR} $<TARGET_FILE:skyreg>
                   ${PROJECT_BINARY_DIR}/dropin_stellarsolver_test)
  set_tests_properties(Dropin.StellarSolverSolvesThroughTheDropins PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()
