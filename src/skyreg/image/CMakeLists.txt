find_package(ZLIB REQUIRED)  # fits_tiles.cc inflates GZIP tiles before cfitsio does
skyreg_add_library(image
  SRCS pixel_buffer.cc image_io.cc fits_io.cc fits_tiles.cc tiff_io.cc png_io.cc jpeg_io.cc
       raw_io.cc preview.cc cairo_api.cc
  DEPS skyreg_util)
# The C libraries are private: their headers appear only in the facade .cc files. cfitsio and
# cairo are not linked but opened on first use (util/cfitsio_api.h, cairo_api.h): headers only.
target_link_libraries(skyreg_image PRIVATE
  skyreg_cfitsio_headers skyreg_cairo_headers PkgConfig::LIBTIFF PkgConfig::LIBPNG
  PkgConfig::LIBRAW JPEG::JPEG ZLIB::ZLIB ${CMAKE_DL_LIBS})
set_source_files_properties(cairo_api.cc PROPERTIES
  COMPILE_DEFINITIONS SKYREG_CAIRO_SONAME="${SKYREG_CAIRO_SONAME}")
# The test writes and reads its fixtures with cfitsio itself (linked directly).
skyreg_add_test(image_test SRCS image_io_test.cc preview_test.cc
  DEPS skyreg_image PkgConfig::CFITSIO PkgConfig::LIBTIFF JPEG::JPEG ZLIB::ZLIB)
# The program must not link cfitsio or cairo (or cfitsio's libcurl): they are opened on first use
# (util/shared_library.h says why). Fails when a target links PkgConfig::CFITSIO / CAIRO again.
if(SKYREG_BUILD_TESTS)
  add_test(NAME Startup.SkyregLinksNeitherCfitsioNorCairo
           COMMAND sh -c "ldd \"$1\" >/dev/null && ! ldd \"$1\" | grep -E 'libcfitsio|libcairo|libcurl'"
                   sh $<TARGET_FILE:skyreg>)
endif()
