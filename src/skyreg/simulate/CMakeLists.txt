skyreg_add_library(simulate SRCS random.cc render.cc DEPS skyreg_util)
skyreg_add_test(simulate_render_test SRCS render_test.cc DEPS skyreg_simulate)
skyreg_add_benchmark(render_benchmark SRCS render_benchmark.cc DEPS skyreg_simulate)
