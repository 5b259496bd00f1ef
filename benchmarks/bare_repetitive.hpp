// The plug-in memory's equation written bare, as the floor of its formulation: integer period
// N = 80, the 3-tap Q = [1/4 1/2 1/4], lead m, one mirrored power-of-two ring — no fractional
// tap, no clamps, no freeze, no non-finite guard, no preview, no flags. Its parameters live in
// memory, as the library's do. Shared by bench_repetitive and bench_callgrind_steps, beside
// `Repetitive<C>` (control/repetitive.hpp), to show what the guards cost.
#pragma once

#include <array>
#include <cstdint>
#include <utility>

namespace bench {

template <class C, class S>
struct BareRepetitive {
  static constexpr std::uint64_t cap = 128, mask = cap - 1;
  C inner;
  std::uint64_t read_offset = 80 + 1, lead = 3, k = 0;
  S q0 = S(0.5), q1 = S(0.25), kr = S(0.05);
  std::array<S, 2 * cap> ring{};

  explicit BareRepetitive(C c) : inner(std::move(c)) {}
  S step(S r, S y) noexcept {
    const S u_fb = inner.step(r, y);
    const S* p = ring.data() + ((k - read_offset) & mask);
    const S u_rc = q1 * p[0] + q0 * p[1] + q1 * p[2];  // taps at delays N + 1, N, N − 1
    ring[k & mask] = u_rc;                              // provisional s(k) = u_rc(k)
    const std::uint64_t slot = (k - lead) & mask;       // s(k − m) += kr e(k)
    const S v = ring[slot] + kr * (r - y);
    ring[slot] = v;
    ring[slot + cap] = v;
    ++k;
    return u_fb + u_rc;
  }
};

}  // namespace bench
