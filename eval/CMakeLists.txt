# Evaluation (issue 23 section 4): everything that measures skyreg rather than being it.
#   testing/     test support (skyreg_testing): synthetic truth per module, shared test helpers;
#                linked by the modules' tests and benchmarks and by bench/ below
#   bench/       the peer-benchmark harness (skyreg_bench): solve-field and SEP runners, scoring
#   experiment/  measurement campaigns over simulated frames (skyreg_experiment), the paper study
#   cli/         the skyreg-eval program: bench, experiment, index selftest (`skyreg bench ...`,
#                `skyreg experiment ...` and `skyreg index selftest ...` run it)
#   fuzz/        the fuzz targets, their corpora and the bad-input table
# The skyreg program, the libraries of src/skyreg/ and the Python module link none of it.
# Headers here are included by their path from the source root ("eval/bench/score.h").
add_subdirectory(testing)
add_subdirectory(experiment)
add_subdirectory(bench)
add_subdirectory(cli)
add_subdirectory(fuzz)
