# skyreg_add_library(NAME SRCS a.cc b.cc DEPS skyreg_util ...)
#   Defines the module library target skyreg_NAME. Headers are included by full path
#   ("skyreg/NAME/foo.h"), so the include root is src/. Libraries carry no source-tree path
#   (the product must not depend on where it was built; eval/bench and eval/experiment add the
#   tools directory they run scripts from).
function(skyreg_add_library name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_library(skyreg_${name} STATIC ${ARG_SRCS})
  target_include_directories(skyreg_${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(skyreg_${name} PUBLIC ${ARG_DEPS})
endfunction()

# skyreg_add_test(NAME SRCS foo_test.cc DEPS skyreg_foo ...)
#   A GoogleTest executable; every TEST becomes one CTest test. Tests find the source tree
#   (fixtures in testdata/) through SKYREG_SOURCE_DIR and ../shared/data through
#   SKYREG_SHARED_DATA_DIR (they skip with a message when it is absent).
function(skyreg_add_test name)
  if(NOT SKYREG_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "TIMEOUT" "SRCS;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SRCS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE
    SKYREG_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SKYREG_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
    SKYREG_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${ARG_TIMEOUT})
endfunction()

# skyreg_add_benchmark(NAME SRCS foo_benchmark.cc DEPS skyreg_foo ...)
#   A Google Benchmark executable, built only with -DSKYREG_BUILD_BENCHMARKS=ON.
function(skyreg_add_benchmark name)
  if(NOT SKYREG_BUILD_BENCHMARKS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SRCS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(${name} PRIVATE
    SKYREG_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SKYREG_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endfunction()
