skyreg_add_library(image
  SRCS pixel_buffer.cc image_io.cc fits_io.cc tiff_io.cc png_io.cc jpeg_io.cc raw_io.cc preview.cc
  DEPS skyreg_util)
# The C libraries are private: their headers appear only in the facade .cc files.
target_link_libraries(skyreg_image PRIVATE
  PkgConfig::CFITSIO PkgConfig::LIBTIFF PkgConfig::LIBPNG PkgConfig::LIBRAW PkgConfig::CAIRO
  JPEG::JPEG)
find_package(ZLIB REQUIRED)
skyreg_add_test(image_test SRCS image_io_test.cc preview_test.cc
  DEPS skyreg_image PkgConfig::CFITSIO PkgConfig::LIBTIFF JPEG::JPEG ZLIB::ZLIB)
