skyreg_add_library(util SRCS error.cc strings.cc paths.cc output_file.cc)
skyreg_add_test(util_test SRCS util_test.cc DEPS skyreg_util)
