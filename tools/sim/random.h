// Seeded, platform-independent random numbers for the simulator.
//
// std::normal_distribution is implementation-defined (libstdc++ and libc++
// produce different sequences), so the simulator draws uniforms from
// std::mt19937_64 (whose output the standard fixes) and turns them into
// Gaussians itself (Box-Muller). Same seed => same numbers on every platform.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace nerfvins::sim {

/// SplitMix64 (Steele et al. 2014): derives independent stream seeds, e.g.
/// one per image from (seed, frame index), so threads never share a stream.
inline uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// Seed of stream `stream` derived from a user seed.
inline uint64_t DeriveSeed(uint64_t seed, uint64_t stream) {
  return SplitMix64(SplitMix64(seed) ^ SplitMix64(stream + 0x632BE59BD9B4E019ull));
}

/// Standard normal N(0, 1) deviates from a seeded mt19937_64.
class GaussianRng {
 public:
  explicit GaussianRng(uint64_t seed) : engine_(seed) {}

  /// Uniform in (0, 1): 53 random bits, never exactly 0.
  double Uniform() {
    return (static_cast<double>(engine_() >> 11) + 0.5) * (1.0 / 9007199254740992.0);
  }

  /// N(0, 1) by the Box-Muller transform (pairs; the second is cached).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = Uniform();
    const double u2 = Uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double phi = 2.0 * M_PI * u2;
    spare_ = r * std::sin(phi);
    has_spare_ = true;
    return r * std::cos(phi);
  }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace nerfvins::sim
