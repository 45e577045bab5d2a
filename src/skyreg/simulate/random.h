// skyreg/simulate/random.h: the simulator's seeded random numbers.
//
// Every random quantity of a simulation (noise, hot pixels, mount error) is drawn from a
// xoshiro256** engine (Blackman & Vigna 2021, "Scrambled linear pseudorandom number
// generators", ACM TOMS 47(4)) whose seed is derived from the user's seed and a stream number
// by SplitMix64 (Steele, Lea, Flood 2014, "Fast splittable pseudorandom number generators"),
// so streams do not overlap in practice and adding a stream does not change the others. The
// engine is written here (eight lines: no Debian library packages it) because
// std::mt19937_64 costs ~9 ns a draw on this class of machine and a 17-Mpixel frame needs
// 2-3 draws per pixel; xoshiro256** passes BigCrush and costs ~1 ns. The samplers below are
// written on top of the raw 64-bit engine output instead of std::normal_distribution /
// std::poisson_distribution, whose algorithms differ between standard libraries: the same
// seed gives the same bytes with any compiler.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

namespace skyreg::simulate {

// Seed of stream `stream` of the simulation seeded with `seed` (SplitMix64 of both).
uint64_t DeriveSeed(uint64_t seed, uint64_t stream);

// xoshiro256**: 256-bit state, 64-bit output; the state is filled by SplitMix64 of the seed
// (the seeding its authors recommend), so no seed gives the all-zero state.
class Xoshiro256StarStar {
 public:
  using result_type = uint64_t;
  explicit Xoshiro256StarStar(uint64_t seed);
  uint64_t operator()() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }
  static constexpr uint64_t min() { return 0; }
  static constexpr uint64_t max() { return ~uint64_t{0}; }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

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
  Xoshiro256StarStar engine_;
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
