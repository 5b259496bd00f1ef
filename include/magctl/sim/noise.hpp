#pragma once
/// \file sim/noise.hpp
/// Counter-based Gaussian noise: n(k) = σ z(seed, stream, k), z ~ N(0, 1), a pure function of
/// its three arguments — the same k gives the same sample in any order of evaluation, in any run.
///
/// Generator (one sample per k):
///
///     key      = mix(mix(seed) + γ (2 stream + 1))                   (a 64-bit key per stream)
///     a, b     = mix(key + γ (2k + 1)),  mix(key + γ (2k + 2))      (two 64-bit words)
///     u1       = (⌊a / 2¹¹⌋ + 1) 2⁻⁵³ ∈ (0, 1],   u2 = ⌊b / 2¹¹⌋ 2⁻⁵³ ∈ [0, 1)
///     z        = √(−2 ln u1) cos(2π u2)                               (Box–Muller)
///
/// `mix` is the SplitMix64 output function and γ = 0x9E3779B97F4A7C15 its Weyl increment
/// (G. L. Steele, D. Lea, C. H. Flood, "Fast splittable pseudorandom number generators",
/// OOPSLA 2014; the constants are those of S. Vigna's reference splitmix64.c): a, b are the
/// (2k+1)-th and (2k+2)-th outputs of the SplitMix64 sequence started at `key`, which passes
/// BigCrush. Box–Muller: G. E. P. Box, M. E. Muller, "A note on the generation of random normal
/// deviates", Ann. Math. Statist. 29 (1958) 610–611; only the cosine branch is used, so each
/// k costs one log, one sqrt and one cos (in double, whatever S: the tails are those of the
/// 53-bit uniforms, |z| ≤ 8.57). Streams and seeds select keys through `mix`, so two streams
/// overlap only if their keys differ by a multiple of γ below the run length: probability
/// ≈ n²/2⁶⁴ for n samples.
///
/// | quantity | meaning                         | unit               |
/// |----------|---------------------------------|--------------------|
/// | σ        | `std_dev`, ≥ 0                  | the signal's unit  |
/// | seed     | selects the realisation         | —                  |
/// | stream   | independent sub-sequence        | —                  |
///
/// `at(k)` is const, noexcept, O(1), allocation-free; `step()` returns at(k) and advances k;
/// `reset()` returns to k = 0.

#include <cmath>
#include <cstdint>
#include <numbers>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"

namespace magctl::sim {

namespace detail {

inline constexpr std::uint64_t splitmix_gamma = 0x9E3779B97F4A7C15ull;

/// The SplitMix64 output function (a bijection of 64-bit words).
[[nodiscard]] constexpr std::uint64_t splitmix64_mix(std::uint64_t z) noexcept {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// The key of (seed, stream).
[[nodiscard]] constexpr std::uint64_t noise_key(std::uint64_t seed, std::uint64_t stream) noexcept {
  return splitmix64_mix(splitmix64_mix(seed) + splitmix_gamma * (2 * stream + 1));
}

/// A standard normal deviate, a pure function of (key, k).
[[nodiscard]] inline double standard_normal(std::uint64_t key, std::uint64_t k) noexcept {
  const std::uint64_t a = splitmix64_mix(key + splitmix_gamma * (2 * k + 1));
  const std::uint64_t b = splitmix64_mix(key + splitmix_gamma * (2 * k + 2));
  constexpr double two_m53 = 1.0 / 9007199254740992.0;  // 2⁻⁵³
  const double u1 = static_cast<double>((a >> 11) + 1) * two_m53;
  const double u2 = static_cast<double>(b >> 11) * two_m53;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace detail

/// White Gaussian noise of standard deviation σ, counter-based (see the file comment).
template <Scalar S>
class GaussianNoise {
 public:
  using scalar_type = S;

  struct Params {
    S std_dev = 0;               ///< σ ≥ 0, finite
    std::uint64_t seed = 1;      ///< any value
    std::uint64_t stream = 0;    ///< any value: independent sequences for one seed
  };

  [[nodiscard]] static Result<GaussianNoise> make(const Params& p) noexcept {
    if (!is_finite(p.std_dev))
      return make_error(ErrorCode::non_finite, "GaussianNoise: std_dev = ", p.std_dev, " must be finite");
    if (p.std_dev < S(0))
      return make_error(ErrorCode::invalid_argument, "GaussianNoise: std_dev = ", p.std_dev, " must be >= 0");
    return GaussianNoise(p);
  }

  /// n(k) = σ z(seed, stream, k): a pure function of k.
  [[nodiscard]] S at(std::uint64_t k) const noexcept {
    return static_cast<S>(static_cast<double>(params_.std_dev) * detail::standard_normal(key_, k));
  }

  /// n(k), then k + 1.
  S step() noexcept { return at(k_++); }

  /// Back to k = 0.
  void reset() noexcept { k_ = 0; }

  /// The index the next `step` returns.
  [[nodiscard]] std::uint64_t index() const noexcept { return k_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

 private:
  explicit GaussianNoise(const Params& p) noexcept : params_(p), key_(detail::noise_key(p.seed, p.stream)) {}

  Params params_;
  std::uint64_t key_ = 0;
  std::uint64_t k_ = 0;
};

}  // namespace magctl::sim
