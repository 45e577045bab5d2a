# sky: the ERFA sky model (time scales, ICRS <-> observed). Uses only the header-only Star record
# from catalog/ (skyreg/catalog/star.h, found through the shared src/ include root).
skyreg_add_library(sky SRCS time.cc observed.cc DEPS skyreg_util Eigen3::Eigen)
target_link_libraries(skyreg_sky PRIVATE PkgConfig::ERFA)

skyreg_add_test(sky_test SRCS time_test.cc observed_test.cc DEPS skyreg_sky)
skyreg_add_test(sky_astropy_test SRCS sky_astropy_test.cc DEPS skyreg_sky)
skyreg_add_benchmark(sky_benchmark SRCS sky_benchmark.cc DEPS skyreg_sky)
