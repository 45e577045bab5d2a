// skyreg/simulate/random.h: the simulator's seeded random numbers.
//
// Every random quantity of a simulation (noise, hot pixels, mount error) is drawn from a
// std::mt19937_64 whose seed is derived from the user's seed and a stream number by SplitMix64
// (Steele, Lea, Flood 2014, "Fast splittable pseudorandom number generators"), so streams do
// not overlap in practice and adding a stream does not change the others. The samplers below
// are written here on top of the raw 64-bit engine output (whose sequence the C++ standard
// fixes) instead of std::normal_distribution / std::poisson_distribution, whose algorithms
// differ between standard libraries: the same seed gives the same bytes with any compiler.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

namespace skyreg::simulate {

// Seed of stream `stream` of the simulation seeded with `seed` (SplitMix64 of both).
uint64_t DeriveSeed(uint64_t seed, uint64_t stream);

class RandomSampler {
 public:
  explicit RandomSampler(uint64_t seed) : engine_(seed) {}

  // Uniform in [0, 1) with 53 random bits.
  double Uniform();
  // Standard normal (Marsaglia polar method; the second value of each pair is kept).
  double Normal();
  // Poisson with mean `mean` >= 0: inversion by sequential search for mean < 10, Hormann's
  // PTRS transformed rejection above ("The transformed rejection method for generating
  // Poisson random variables", Insurance: Mathematics and Economics 12, 1993). When the same
  // mean (< kTableMaxMean) comes twice in a row, as a flat sky background does, draws use
  // inversion through a cached cumulative table of that mean instead (same law, faster).
  double Poisson(double mean);
  // Uniform integer in [0, n), n > 0.
  uint64_t Index(uint64_t n);

 private:
  std::mt19937_64 engine_;
  bool has_spare_normal_ = false;
  double spare_normal_ = 0;
  // Inversion table of the last mean seen (see Poisson).
  static constexpr double kTableMaxMean = 1000;
  double last_mean_ = -1;
  double table_mean_ = -1;
  std::vector<double> table_cdf_;
  double PoissonByTable(double mean);
};

}  // namespace skyreg::simulate
