skyreg_add_library(util SRCS error.cc strings.cc paths.cc output_file.cc shared_library.cc cfitsio_api.cc
  verified_file.cc binomial.cc)
# cfitsio is opened on first use (shared_library.h): its headers and SONAME, not the library.
target_link_libraries(skyreg_util PRIVATE skyreg_cfitsio_headers PkgConfig::XXHASH ${CMAKE_DL_LIBS})
set_source_files_properties(cfitsio_api.cc PROPERTIES
  COMPILE_DEFINITIONS SKYREG_CFITSIO_SONAME="${SKYREG_CFITSIO_SONAME}")
skyreg_add_test(util_test SRCS util_test.cc shared_library_test.cc json_read_test.cc threads_test.cc
  conventions_test.cc verified_file_test.cc binomial_test.cc
  DEPS skyreg_util nlohmann_json::nlohmann_json Threads::Threads)
