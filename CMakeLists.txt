cmake_minimum_required(VERSION 3.20)
project(skyreg VERSION 0.1.0 LANGUAGES C CXX)
# The version's one source (the line above): skyreg/version.h for the program and the Python
# module, and setup.py reads that line for the package metadata.
configure_file(cmake/version.h.in ${PROJECT_BINARY_DIR}/generated/skyreg/version.h @ONLY)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Position-independent libraries: the Python module (python/) links them into a shared object.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SKYREG_BUILD_TESTS "Build the GoogleTest tests" ON)
option(SKYREG_BUILD_BENCHMARKS "Build the Google Benchmark benchmarks" OFF)
option(SKYREG_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(SKYREG_FUZZ "Build the libFuzzer targets (clang; docs/fuzzing.md)" OFF)

add_compile_options(-Wall -Wextra)
if(SKYREG_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(SKYREG_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(PkgConfig REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 CONFIG QUIET)
pkg_check_modules(ERFA REQUIRED IMPORTED_TARGET erfa)
pkg_check_modules(CFITSIO REQUIRED IMPORTED_TARGET cfitsio)
pkg_check_modules(WCSLIB REQUIRED IMPORTED_TARGET wcslib)
pkg_check_modules(LIBRAW REQUIRED IMPORTED_TARGET libraw)
pkg_check_modules(LIBTIFF REQUIRED IMPORTED_TARGET libtiff-4)
pkg_check_modules(LIBPNG REQUIRED IMPORTED_TARGET libpng)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)  # cache checksums (util/verified_file.h)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)  # KStars' deep-sky catalogue (catalog/deep_sky.h)
find_package(JPEG REQUIRED)
# cfitsio and cairo are opened on first use, not linked (cmake/SkyregLazyLibraries.cmake).
include(cmake/SkyregLazyLibraries.cmake)

if(SKYREG_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(SKYREG_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

include(cmake/SkyregHelpers.cmake)

# The pipeline's modules in layer order: each links only modules listed before it
# (ARCHITECTURE.md). The skyreg program and the Python module link these and nothing else.
set(SKYREG_MODULES util catalog sky camera rig image detect predict simulate identify blind calibrate solve register night batch)
foreach(module ${SKYREG_MODULES})
  add_subdirectory(src/skyreg/${module})
endforeach()
add_subdirectory(src/skyreg/cli)
# Drop-in programs for ASTAP's and astrometry.net's callers (astap_cli, solve-field, wcsinfo).
add_subdirectory(src/skyreg/dropin)
# skyreg serve: nova.astrometry.net's API (the skyreg program links it).
add_subdirectory(src/skyreg/serve)
# Evaluation, out of the product (issue 23 section 4): test support (skyreg_testing, linked by
# the modules' tests), benchmarks, experiments, fuzz targets and the skyreg-eval program.
add_subdirectory(eval)
# The Python package (pybind11): build/python/skyreg (docs/python.md).
add_subdirectory(python)
# The product links no evaluation code: no symbol of skyreg::bench, skyreg::experiment or
# skyreg::testing in the skyreg program or the Python module when it is built (nm; issue 23
# section 4; a sanitizer build has no Python module).
if(SKYREG_BUILD_TESTS)
  set(SKYREG_PRODUCTS $<TARGET_FILE:skyreg>)
  if(TARGET skyreg_python)
    list(APPEND SKYREG_PRODUCTS $<TARGET_FILE:skyreg_python>)
  endif()
  add_test(NAME Layout.ProductLinksNoEvaluationCode
           COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/eval/cli/product_links_no_eval_test.py
                   $<TARGET_FILE:skyreg-eval> ${SKYREG_PRODUCTS})
  set_tests_properties(Layout.ProductLinksNoEvaluationCode PROPERTIES TIMEOUT 60)
endif()
