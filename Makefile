# skyreg front door. Each target does its own set-up on a fresh Debian 12 machine.
#   make demo    the main job on the embedded default data (simulated multi-camera observation)
#   make test    build and run the whole test suite
#   make build   install what is missing and build into build/ (program: build/skyreg)
#   make bench   build and run the benchmarks (separate from tests; they print ratios to peers)
#   make asan    build and run the tests under AddressSanitizer + UBSan (build-asan/)
#   make fuzz    build the libFuzzer targets with clang and run each FUZZ_SECONDS (docs/fuzzing.md)
JOBS ?= $(shell nproc)
BUILD ?= build

.PHONY: deps build test demo bench asan fuzz clean
deps:
	@tools/install_deps.sh

build: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release >/dev/null
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

demo: build
	@tools/demo.sh $(BUILD)/skyreg

bench: deps
	@tools/install_deps.sh --peers
	@cmake -S . -B build-bench -DCMAKE_BUILD_TYPE=Release -DSKYREG_BUILD_BENCHMARKS=ON -DSKYREG_BUILD_TESTS=OFF >/dev/null
	@cmake --build build-bench -j $(JOBS)
	@tools/run_benchmarks.sh build-bench

# -O1 -g1 (line tables): half the compile time of -O2 -g under the sanitizers, reports keep
# file:line. Tests labelled no_sanitizer (their time is a browser's or hundreds of process
# starts, and every path they reach runs under the sanitizers in another test) are left out,
# and so are the five heaviest gtest cases named in ASAN_SKIP (gtest_discover_tests gives no
# per-case label): 370 of the 1,223 test-seconds under ASan on 2026-12-24, each a repetition of
# a path another case runs under the sanitizers (docs/fuzzing.md section 3 names the other).
ASAN_FLAGS = -O1 -g1 -DNDEBUG
ASAN_SKIP = ^(Bench\.WideSmokeDiagonalFisheye|JointFit\.CovarianceIsHonest|RealImages\.BlindSolvesAgreeWithAstrometryNet|PaperStudy\.FiguresAgreeWithThePaperAndTheTruth|SolveImage\.FisheyesFromTheirHintsMatchTheTruthToTheHorizon)$$
asan: deps
	@cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSKYREG_SANITIZE=ON \
	  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$(ASAN_FLAGS)" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$(ASAN_FLAGS)" >/dev/null
	@cmake --build build-asan -j $(JOBS)
	@cd build-asan && LSAN_OPTIONS=suppressions=$(CURDIR)/tools/lsan.supp ctest --output-on-failure -j $(JOBS) -LE no_sanitizer -E '$(ASAN_SKIP)'

# 25 s per target (half with a memory cap, half without): 23 targets ~ 10 min of fuzzing, a
# CI-sized budget (docs/fuzzing.md). Not part of .ci/run: the test suite replays the corpora.
FUZZ_SECONDS ?= 25
fuzz: deps
	@tools/install_deps.sh --fuzz
	@CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSKYREG_FUZZ=ON -DSKYREG_SANITIZE=ON -DSKYREG_BUILD_TESTS=OFF >/dev/null
	@cmake --build build-fuzz -j $(JOBS) --target fuzz_all
	@tools/run_fuzz.sh build-fuzz $(FUZZ_SECONDS)

clean:
	rm -rf build build-bench build-asan build-fuzz
