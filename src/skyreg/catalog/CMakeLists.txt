skyreg_add_library(catalog
  SRCS catalog.cc catalog_cache.cc kstars_reader.cc cds_readers.cc csv_reader.cc
       stellarium_reader.cc astrometry_index_reader.cc deep_sky.cc
  DEPS skyreg_util skyreg_image Eigen3::Eigen PkgConfig::SQLITE3)
skyreg_add_test(catalog_test
  SRCS catalog_test.cc kstars_test.cc readers_test.cc stellarium_test.cc astrometry_index_test.cc
  DEPS skyreg_catalog)
skyreg_add_benchmark(catalog_benchmark
  SRCS catalog_benchmark.cc
  DEPS skyreg_catalog)
