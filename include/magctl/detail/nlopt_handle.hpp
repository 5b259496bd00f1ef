#pragma once
/// \file detail/nlopt_handle.hpp
/// Ownership of an NLopt optimiser (its C API's nlopt_opt), shared by the prediction-error
/// fit (ident/) and the tuner (tune/). Opt-in with them: needs the CMake target magctl::nlopt.

#if !defined(MAGCTL_HAS_NLOPT)
#error "magctl: this header needs NLopt: link the CMake target magctl::nlopt (target_link_libraries(app PRIVATE magctl::nlopt)); without CMake, define MAGCTL_HAS_NLOPT and link -lnlopt"
#endif

#include <nlopt.h>

namespace magctl::detail {

/// Owns an nlopt_opt: created with the algorithm and dimension, destroyed with the handle.
/// `get()` is null when NLopt could not create it (out of memory, bad algorithm).
class NloptHandle {
 public:
  NloptHandle(nlopt_algorithm alg, unsigned n) noexcept : opt_(nlopt_create(alg, n)) {}
  ~NloptHandle() {
    if (opt_ != nullptr) nlopt_destroy(opt_);
  }
  NloptHandle(const NloptHandle&) = delete;
  NloptHandle& operator=(const NloptHandle&) = delete;
  [[nodiscard]] nlopt_opt get() const noexcept { return opt_; }

 private:
  nlopt_opt opt_;
};

}  // namespace magctl::detail
