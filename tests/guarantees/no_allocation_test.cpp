// Guarantee: no per-sample function of the allocation-free core touches the heap.
//
// Three independent detectors watch every armed region:
//   1. every global operator new / new[] (all overloads: plain, nothrow, aligned) is replaced
//      and counts;
//   2. malloc, calloc, realloc, free, aligned_alloc, posix_memalign and memalign are
//      interposed (this executable defines them, forwarding to glibc's __libc_* entry points)
//      and count — Eigen's dynamic matrices call malloc directly, which (1) would miss;
//   3. Eigen's own EIGEN_RUNTIME_NO_MALLOC check, with assertions on (NDEBUG is undefined at
//      the very top of this file), is switched to "forbidden" around the step loops: any
//      Eigen heap allocation aborts the test.
// Under AddressSanitizer (GCC's __SANITIZE_ADDRESS__, Clang's __has_feature) the sanitizer
// owns malloc, so (2) is compiled out and only (1) and (3) run; the test says so when it starts.
//
// Each component is constructed first (allocation allowed), then stepped ~1000 times with the
// counters armed, on inputs that vary and include NaN/inf samples so that the fault paths
// are covered too. Positive controls prove that each detector fires.

#undef NDEBUG  // keep Eigen's eigen_assert (and so its no-malloc check) alive in every build type
#define EIGEN_RUNTIME_NO_MALLOC

#include <cassert>
#include <cerrno>
#include <csignal>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <new>

#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>

#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <vector>

#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/error_feedback.hpp"
#include "magctl/control/limiter.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/pid_incremental.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/sliding_surface.hpp"
#include "magctl/control/super_twisting.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/core/delay_line.hpp"
#include "magctl/ident/rls.hpp"
#include "magctl/ident/streaming_arx.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/model/transfer_function.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "support/check.hpp"

#ifdef NDEBUG
#error "no_allocation_test needs assertions: Eigen's EIGEN_RUNTIME_NO_MALLOC check is an eigen_assert"
#endif

#if defined(__SANITIZE_ADDRESS__)
#define MAGCTL_NOALLOC_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MAGCTL_NOALLOC_ASAN 1
#endif
#endif
#ifndef MAGCTL_NOALLOC_ASAN
#define MAGCTL_NOALLOC_ASAN 0
#endif

// ---- The counters ---------------------------------------------------------------------------

namespace {

// Thread-local: a heap call on another thread (there is none in this binary) is not ours.
// Constant-initialised PODs in the executable use static TLS, safe to touch from malloc.
thread_local bool t_armed = false;
thread_local long t_news = 0;     // operator new / new[] calls
thread_local long t_mallocs = 0;  // malloc-family calls (not via operator new)
thread_local long t_frees = 0;    // free / operator delete calls

inline void count(long& c) noexcept {
  if (t_armed) ++c;
}

}  // namespace

#if !MAGCTL_NOALLOC_ASAN
extern "C" {
void* __libc_malloc(std::size_t) noexcept;
void* __libc_calloc(std::size_t, std::size_t) noexcept;
void* __libc_realloc(void*, std::size_t) noexcept;
void* __libc_memalign(std::size_t, std::size_t) noexcept;
void __libc_free(void*) noexcept;

void* malloc(std::size_t n) noexcept {
  count(t_mallocs);
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  count(t_mallocs);
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) noexcept {
  count(t_mallocs);
  return __libc_realloc(p, n);
}
void free(void* p) noexcept {
  if (p) count(t_frees);
  __libc_free(p);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) noexcept {
  count(t_mallocs);
  return __libc_memalign(alignment, n);
}
void* memalign(std::size_t alignment, std::size_t n) noexcept {
  count(t_mallocs);
  return __libc_memalign(alignment, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) noexcept {
  count(t_mallocs);
  if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) return EINVAL;
  void* p = __libc_memalign(alignment, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
}  // extern "C"
#endif

namespace {

// operator new forwards to the allocator below the malloc hook, so one allocation counts once.
void* raw_alloc(std::size_t n) noexcept {
#if MAGCTL_NOALLOC_ASAN
  return std::malloc(n == 0 ? 1 : n);
#else
  return __libc_malloc(n == 0 ? 1 : n);
#endif
}
void* raw_aligned_alloc(std::size_t n, std::size_t alignment) noexcept {
  if (alignment < sizeof(void*)) alignment = sizeof(void*);
#if MAGCTL_NOALLOC_ASAN
  void* p = nullptr;
  return posix_memalign(&p, alignment, n == 0 ? 1 : n) == 0 ? p : nullptr;
#else
  return __libc_memalign(alignment, n == 0 ? 1 : n);
#endif
}
void raw_free(void* p) noexcept {
  if (p) count(t_frees);
#if MAGCTL_NOALLOC_ASAN
  std::free(p);
#else
  __libc_free(p);
#endif
}

void* counted_new(std::size_t n) {
  count(t_news);
  if (void* p = raw_alloc(n)) return p;
  throw std::bad_alloc();
}
void* counted_new(std::size_t n, std::align_val_t a) {
  count(t_news);
  if (void* p = raw_aligned_alloc(n, static_cast<std::size_t>(a))) return p;
  throw std::bad_alloc();
}
void* counted_new_nothrow(std::size_t n) noexcept {
  count(t_news);
  return raw_alloc(n);
}
void* counted_new_nothrow(std::size_t n, std::align_val_t a) noexcept {
  count(t_news);
  return raw_aligned_alloc(n, static_cast<std::size_t>(a));
}

}  // namespace

void* operator new(std::size_t n) { return counted_new(n); }
void* operator new[](std::size_t n) { return counted_new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return counted_new_nothrow(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return counted_new_nothrow(n); }
void* operator new(std::size_t n, std::align_val_t a) { return counted_new(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_new(n, a); }
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  return counted_new_nothrow(n, a);
}
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  return counted_new_nothrow(n, a);
}
void operator delete(void* p) noexcept { raw_free(p); }
void operator delete[](void* p) noexcept { raw_free(p); }
void operator delete(void* p, std::size_t) noexcept { raw_free(p); }
void operator delete[](void* p, std::size_t) noexcept { raw_free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { raw_free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { raw_free(p); }
void operator delete(void* p, std::align_val_t) noexcept { raw_free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { raw_free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { raw_free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { raw_free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { raw_free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { raw_free(p); }

using namespace magctl;
using magctl::test::for_each_constant;
using magctl::test::for_each_type;
namespace mou = magctl::presets::mou2002;

namespace {

/// Heap traffic seen inside one armed region.
struct Tally {
  long news = 0;
  long mallocs = 0;
  long frees = 0;
  [[nodiscard]] long total() const { return news + mallocs + frees; }
};

/// Runs `body` with every detector armed; Eigen's check aborts on the spot, the counters report.
template <class F>
Tally heap_calls_in(F&& body) {
  t_news = t_mallocs = t_frees = 0;
  Eigen::internal::set_is_malloc_allowed(false);
  t_armed = true;
  body();
  t_armed = false;
  Eigen::internal::set_is_malloc_allowed(true);
  return Tally{t_news, t_mallocs, t_frees};
}

/// Keeps a value (or the memory behind a pointer) alive for the optimiser.
template <class T>
void escape(const T& v) {
  asm volatile("" : : "g"(&v) : "memory");
}

void require_heap_free(const char* what, const Tally& t) {
  INFO(what << ": operator new " << t.news << ", malloc family " << t.mallocs << ", free/delete " << t.frees);
  CHECK(t.news == 0);
  CHECK(t.mallocs == 0);
  CHECK(t.frees == 0);
}

constexpr int steps = 1000;
constexpr std::size_t table = 1024;

/// `heap_calls_in` around `steps` calls of `body(k, i)` (i = k mod table: the index into the
/// signal tables), then `after()` (a reset, say) still inside the armed region.
template <class F, class G>
Tally heap_calls_per_step(F&& body, G&& after) {
  return heap_calls_in([&] {
    for (int k = 0; k < steps; ++k) body(k, static_cast<std::size_t>(k) % table);
    after();
  });
}
template <class F>
Tally heap_calls_per_step(F&& body) {
  return heap_calls_per_step(body, [] {});
}

/// Inputs that vary from sample to sample: a 50 Hz reference at 4 kHz (µm), a plausible
/// measurement, a command (V); the `faulty_` copies put NaN/±inf into a few samples.
template <class S>
struct Signals {
  std::array<S, table> r{}, y{}, u{}, r_faulty{}, y_faulty{};
  Signals() {
    const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
    for (std::size_t k = 0; k < table; ++k) {
      const double t = double(k) / 4000.0;
      r[k] = S(30 * std::sin(2 * std::numbers::pi * 50 * t));
      y[k] = S(27 * std::sin(2 * std::numbers::pi * 50 * t - 0.3) + 0.2 * std::sin(0.77 * double(k)));
      u[k] = S(2 * std::sin(2 * std::numbers::pi * 40 * t) + std::sin(2 * std::numbers::pi * 60 * t + 1.0));
      r_faulty[k] = k % 211 == 17 ? (k % 2 ? nan : -inf) : r[k];
      y_faulty[k] = k % 97 == 13 ? (k % 2 ? inf : nan) : y[k];
    }
  }
};

template <class S>
const char* scalar_name() {
  return std::is_same_v<S, float> ? "float" : "double";
}

/// The thesis's observer (§4.3: s = −5, −5) mapped to z = e^{sT} at 4 kHz.
template <class S, int N>
Vec<S, N> observer_gain_from_s(const DiscreteStateSpace<S, N, 1, 1>& model) {
  std::array<std::complex<S>, N> s{};
  for (auto& p : s) p = std::complex<S>(S(-5), S(0));
  return place_observer_poles_from_s<S, N>(model, s).value();
}

/// A fast observer with real z-plane poles 0.4, 0.45, ..., designed in double (float refuses
/// the weakly observable 5-state model: cond(obsv) ≈ 2e5 > 1/√ε) and rounded to S; the
/// observer's own make() then checks the rounded gain's error dynamics in S.
template <class S, int N>
Vec<S, N> fast_gain(const DiscreteStateSpace<S, N, 1, 1>& model, ObserverForm form = ObserverForm::predictor) {
  std::array<std::complex<double>, N> z{};
  for (int i = 0; i < N; ++i) z[static_cast<std::size_t>(i)] = std::complex<double>(0.4 + 0.05 * i, 0);
  const auto m = DiscreteStateSpace<double, N, 1, 1>::make(model.A().template cast<double>(),
                                                           model.B().template cast<double>(),
                                                           model.C().template cast<double>(),
                                                           model.D().template cast<double>(), double(model.sample_time()))
                     .value();
  return place_observer_poles<double, N>(m, z, form).value().template cast<S>();
}

/// The thesis's model without its feedthrough (D = 0), for measure_first compositions.
template <class S>
DiscreteStateSpace<S, 2> model_without_feedthrough() {
  const auto full = mou::delay_free_state_space<S>();
  return DiscreteStateSpace<S, 2>::make(full.A(), full.B(), full.C(), Mat<S, 1, 1>::Zero(), full.sample_time())
      .value();
}

/// Closed loop u = c.step(r, y); y = plant.step(u), with faulty samples in r and y.
template <class Ctrl, class Plant, class S>
Tally closed_loop_heap_calls(Ctrl& c, Plant& plant, const Signals<S>& sig, S& sink) {
  return heap_calls_in([&] {
    S y = plant.output();
    for (int k = 0; k < steps; ++k) {
      const std::size_t i = static_cast<std::size_t>(k) % table;
      const bool bad_y = i % 97 == 13;
      const S u = c.step(sig.r_faulty[i], bad_y ? sig.y_faulty[i] : y);
      y = plant.step(u);
      sink += u;
    }
  });
}

}  // namespace

// ---- Positive controls: each detector fires ---------------------------------------------------

TEST_CASE("The counters see operator new, and (without ASan) malloc and Eigen's dynamic matrices",
          "[guarantees][no_allocation]") {
  std::printf("no_allocation_test: %s\n",
              MAGCTL_NOALLOC_ASAN
                  ? "AddressSanitizer build: counting operator new only (malloc belongs to ASan); "
                    "Eigen's EIGEN_RUNTIME_NO_MALLOC assertion still guards Eigen's allocations"
                  : "counting operator new/new[] and malloc/calloc/realloc/free/aligned_alloc/"
                    "posix_memalign/memalign; EIGEN_RUNTIME_NO_MALLOC assertion armed");

  // An empty region counts nothing (the detectors do not fire by themselves).
  const Tally idle = heap_calls_in([] {});
  CHECK(idle.total() == 0);

  // std::vector::push_back inside an armed region is counted as operator new.
  std::vector<double> v;
  const Tally vec = heap_calls_in([&] {
    v.push_back(1.0);
    escape(v.data());
  });
  CHECK(vec.news >= 1);
  v.clear();
  v.shrink_to_fit();

  // new[] and aligned new are counted too.
  const Tally arrays = heap_calls_in([] {
    auto* a = new int[7];
    escape(a);
    delete[] a;
    auto* b = ::operator new(64, std::align_val_t{64});
    escape(b);
    ::operator delete(b, std::align_val_t{64});
  });
  CHECK(arrays.news == 2);
  CHECK(arrays.frees == 2);

#if !MAGCTL_NOALLOC_ASAN
  // malloc called directly — as Eigen's dynamic matrices do — is counted.
  const Tally direct = heap_calls_in([] {
    void* p = std::malloc(24);
    escape(p);
    std::free(p);
  });
  CHECK(direct.mallocs == 1);
  CHECK(direct.frees == 1);
  CHECK(direct.news == 0);

  // A dynamic-size Eigen matrix, with Eigen's own check switched off for the moment, reaches
  // the malloc hook and not operator new: the reason for interposing malloc.
  t_news = t_mallocs = t_frees = 0;
  t_armed = true;
  {
    Eigen::MatrixXd m(6, 6);
    m.setOnes();
    escape(m.data());
  }
  t_armed = false;
  CHECK(t_mallocs >= 1);
  CHECK(t_news == 0);
#endif
}

TEST_CASE("Eigen's EIGEN_RUNTIME_NO_MALLOC check is live: an armed dynamic allocation aborts",
          "[guarantees][no_allocation]") {
  // Inside an armed region the flag reads "forbidden".
  bool allowed_inside = true;
  heap_calls_in([&] { allowed_inside = Eigen::internal::is_malloc_allowed(); });
  CHECK_FALSE(allowed_inside);
  CHECK(Eigen::internal::is_malloc_allowed());

  // A child process that allocates a dynamic matrix while forbidden dies of the assertion.
  std::fflush(nullptr);
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    std::signal(SIGABRT, SIG_DFL);  // not Catch's handler: the child must simply die
    if (std::freopen("/dev/null", "w", stderr) == nullptr || std::freopen("/dev/null", "w", stdout) == nullptr)
      _exit(3);
    Eigen::internal::set_is_malloc_allowed(false);
    Eigen::VectorXd x(32);
    x.setZero();
    escape(x.data());
    _exit(0);  // reached only if the check is dead
  }
  int status = 0;
  REQUIRE(waitpid(child, &status, 0) == child);
  CHECK(WIFSIGNALED(status));
  CHECK(WTERMSIG(status) == SIGABRT);
}

// ---- model/ ----------------------------------------------------------------------------------

TEMPLATE_TEST_CASE("model/: TransferFunction, DiscretePlant, DelayedPlant and DelayLine step without the heap",
                   "[guarantees][no_allocation][model]", float, double) {
  using S = TestType;
  INFO(scalar_name<S>());
  const Signals<S> sig;
  S sink = 0;

  auto tf = TransferFunction<S>::make(mou::transfer_numerator<S>(), mou::transfer_denominator<S>(),
                                      mou::transfer_dead_time)
                .value();
  require_heap_free("TransferFunction::step", heap_calls_per_step([&](int, std::size_t i) {
                      sink += tf.step(i % 97 == 13 ? sig.y_faulty[i] : sig.u[i]);  // NaN/inf held
                    }));

  auto fir = TransferFunction<S>::make(mou::fir_numerator<S>(), Polynomial<S>::make({S(1)}).value(), 0).value();
  require_heap_free("TransferFunction::step (FIR, eq. 3.8)",
                    heap_calls_per_step([&](int, std::size_t i) { sink += fir.step(sig.u[i]); }));

  auto plant = DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>()).value();
  require_heap_free("DiscretePlant<2>::step",
                    heap_calls_per_step([&](int, std::size_t i) { sink += plant.step(sig.u[i]); }));

  auto plant5 = DiscretePlant<S, 5>::make(mou::faithful_state_space<S>()).value();
  require_heap_free("DiscretePlant<5>::step",
                    heap_calls_per_step([&](int, std::size_t i) { sink += plant5.step(sig.u[i]); }));

  auto delayed = DelayedPlant<S, 2>::make(mou::faithful_realisation<S>()).value();
  require_heap_free("DelayedPlant<2>::step",
                    heap_calls_per_step([&](int, std::size_t i) { sink += delayed.step(sig.u[i]); }));

  auto line = DelayLine<S, 16>::make(3).value();
  require_heap_free("DelayLine::step", heap_calls_per_step([&](int, std::size_t i) { sink += line.step(sig.u[i]); }));

  require_heap_free("reset()", heap_calls_in([&] {
                      tf.reset();
                      plant.reset();
                      plant5.reset();
                      delayed.reset();
                      line.reset();
                    }));
  CHECK(std::isfinite(sink));
}

// ---- observe/ --------------------------------------------------------------------------------

TEMPLATE_TEST_CASE("observe/: LuenbergerObserver in both forms steps without the heap",
                   "[guarantees][no_allocation][observe]", float, double) {
  using S = TestType;
  INFO(scalar_name<S>());
  const Signals<S> sig;
  S sink = 0;
  const auto model = mou::delay_free_state_space<S>();  // D ≠ 0
  const auto model0 = model_without_feedthrough<S>();   // D = 0
  const auto model5 = mou::faithful_state_space<S>();   // 5 states, D = 0

  auto run = [&](const char* what, auto& obs) {
    require_heap_free(what, heap_calls_per_step(
                                [&](int, std::size_t i) {
                                  obs.step(i % 211 == 17 ? sig.r_faulty[i] : sig.u[i], sig.y_faulty[i]);
                                  sink += obs.estimate()[0];
                                },
                                [&] { obs.reset(); }));
  };
  auto pred = LuenbergerObserver<S, 2>::make(model, observer_gain_from_s(model)).value();
  run("LuenbergerObserver<2> predictor, D != 0, thesis poles", pred);
  using Current2 = LuenbergerObserver<S, 2, ObserverForm::current>;
  auto cur = Current2::make(model, fast_gain(model, ObserverForm::current)).value();
  run("LuenbergerObserver<2> current, D != 0", cur);
  auto cur0 = Current2::make(model0, fast_gain(model0, ObserverForm::current)).value();
  run("LuenbergerObserver<2> current, D = 0", cur0);
  auto pred5 = LuenbergerObserver<S, 5>::make(model5, fast_gain(model5)).value();
  run("LuenbergerObserver<5> predictor", pred5);
  // (No 5-state current form: the delay states make A singular, which that form refuses.)

  // The two-call protocol a controller uses.
  require_heap_free("LuenbergerObserver correct()/predict()", heap_calls_per_step([&](int, std::size_t i) {
                      cur0.correct(sig.y_faulty[i]);
                      sink += cur0.estimate()[1];
                      cur0.predict(sig.u[i]);
                    }));
  // The composed controllers' fused sample (the caller has tested y).
  auto run_advance = [&](const char* what, auto& obs) {
    require_heap_free(what, heap_calls_per_step(
                                [&](int, std::size_t i) {
                                  const bool y_valid = i % 97 != 13;
                                  obs.advance(sig.u[i], y_valid ? sig.y[i] : sig.y_faulty[i], y_valid);
                                  sink += obs.prediction()[0];
                                },
                                [&] { obs.reset(); }));
  };
  run_advance("LuenbergerObserver<2>::advance, predictor", pred);
  run_advance("LuenbergerObserver<2>::advance, current, D != 0", cur);
  run_advance("LuenbergerObserver<5>::advance, predictor", pred5);
  CHECK(std::isfinite(sink));
}

// ---- control/: error feedback --------------------------------------------------------------

TEMPLATE_TEST_CASE("control/: Pid, IncrementalPid, OutputLimiter and ErrorFeedbackController step without the heap",
                   "[guarantees][no_allocation][control]", float, double) {
  using S = TestType;
  INFO(scalar_name<S>());
  const Signals<S> sig;
  S sink = 0;
  constexpr S T = S(1) / S(4000);

  auto run = [&](const char* what, auto& c) {
    require_heap_free(what,
                      heap_calls_per_step([&](int, std::size_t i) { sink += c.step(sig.r_faulty[i], sig.y_faulty[i]); },
                                          [&] { c.reset(); }));
  };

  // The thesis's PID (§4.2): Kp = 0.45, Ki = 0, Kd = 1e-5, ±4 V.
  auto pid = Pid<S>::make({.kp = S(0.45), .kd = S(1e-5), .sample_time = T, .limits = mou::command_limits<S>()}).value();
  run("Pid (thesis gains, clamping)", pid);
  auto pid_bc = Pid<S, AntiWindup::back_calculation>::make({.kp = S(0.2),
                                                           .ki = S(300),
                                                           .kd = S(1e-5),
                                                           .sample_time = T,
                                                           .filter_tf = S(5e-4),
                                                           .b = S(0.7),
                                                           .c = S(0),
                                                           .kt = S(1000),
                                                           .limits = mou::command_limits<S>(),
                                                           .max_rate = S(0.05)})
                    .value();
  run("Pid (filtered derivative on measurement, back-calculation, rate limit)", pid_bc);
  require_heap_free(
      "Pid with feed-forward, manual mode, set_params", heap_calls_per_step([&](int k, std::size_t i) {
        if (k == 300) (void)pid_bc.set_manual(S(1));
        if (k == 400) pid_bc.set_auto();
        if (k == 500)
          (void)pid_bc.set_params(
              {.kp = S(0.3), .ki = S(100), .sample_time = T, .kt = S(500), .limits = mou::command_limits<S>()});
        sink += pid_bc.step(sig.r_faulty[i], sig.y_faulty[i], sig.u[i]);
      }));

  auto inc = IncrementalPid<S>::make({.kp = S(0.45), .kd = S(1e-5), .sample_time = T, .limits = mou::command_limits<S>()})
                 .value();
  run("IncrementalPid (thesis gains)", inc);

  auto lim = OutputLimiter<S>::make(mou::command_limits<S>(), S(0.1)).value();
  require_heap_free("OutputLimiter::apply",
                    heap_calls_per_step([&](int, std::size_t i) { sink += lim.apply(S(0.3) * sig.y_faulty[i]); }));
  auto amp = AmplitudeLimiter<S>::make(mou::command_limits<S>()).value();
  require_heap_free("AmplitudeLimiter::apply and OutputLimiter::limit", heap_calls_in([&] {
                      Fault flags = Fault::none;
                      for (int k = 0; k < steps; ++k) {
                        const S v = S(0.3) * sig.y_faulty[static_cast<std::size_t>(k) % table];
                        sink += amp.apply(v) + lim.limit(v, flags) + amp.limit(v, flags);
                      }
                      escape(flags);
                    }));

  auto thesis_pid =
      make_error_feedback(IncrementalPid<S>::make({.kp = S(0.45), .kd = S(1e-5), .sample_time = T}),
                          mou::command_limits<S>())
          .value();
  run("ErrorFeedbackController<IncrementalPid> (the thesis's PID controller)", thesis_pid);
  auto pos = make_error_feedback(Pid<S>::make({.kp = S(0.2), .ki = S(200), .kd = S(1e-5), .sample_time = T,
                                               .filter_tf = T}),
                                 mou::command_limits<S>(), S(0.2))
                 .value();
  run("ErrorFeedbackController<Pid>", pos);
  CHECK(std::isfinite(sink));
}

// ---- control/: sliding mode ------------------------------------------------------------------

TEMPLATE_TEST_CASE("control/: sliding surfaces, switching terms and every sliding-mode law step without the heap",
                   "[guarantees][no_allocation][control]", float, double) {
  using S = TestType;
  INFO(scalar_name<S>());
  const Signals<S> sig;
  S sink = 0;
  const auto model = mou::delay_free_state_space<S>();

  for_each_constant<1, 2, 3>([&](auto n) {
    constexpr int order = decltype(n)::value;
    for (bool integral : {true, false}) {
      SlidingSurfaceParams<S> p;
      p.integral = integral;
      p.derivative_time_constant = order == 3 ? S(1e-3) : S(0);
      p.integration = order == 2 ? Integration::trapezoid : Integration::rectangle;
      auto surface = SlidingSurface<S, order>::make(p).value();
      require_heap_free("SlidingSurface::update", heap_calls_per_step(
                                                      [&](int k, std::size_t i) {
                                                        sink += surface.update(sig.r_faulty[i] - sig.y[i], k % 50 != 0);
                                                      },
                                                      [&] { surface.reset(); }));
      require_heap_free(
          "SlidingSurface::update_finite",
          heap_calls_per_step(
              [&](int k, std::size_t i) { sink += surface.update_finite(sig.r[i] - sig.y[i], k % 50 != 0); },
              [&] { surface.reset(); }));
    }
  });

  for_each_type<Sign, Saturation, Tanh>([&](auto f) {
    auto sw = FixedGainSwitching<S, typename decltype(f)::type>::make({S(2), S(0.5)}).value();
    require_heap_free("FixedGainSwitching::term",
                      heap_calls_per_step([&](int, std::size_t i) { sink += sw.term(sig.y[i]); }));
  });
  for_each_type<Sign, Saturation, Tanh, TimeVaryingLayer>([&](auto layer) {
    VariableGainParams<S> p;
    p.a = S(1.2);
    p.gain_max = S(4);
    auto sw = VariableGainSwitching<S, typename decltype(layer)::type>::make(p).value();
    require_heap_free(
        "VariableGainSwitching::step",
        heap_calls_per_step(
            [&](int, std::size_t i) { sink += sw.step(sig.y[i], sig.u[i], S(0.5) * sig.u[(i + 1) % table]); },
            [&] { sw.reset(); }));
  });
  auto sta = SuperTwisting<S>::make({S(1), S(50), S(2), S(0), S(0.00025)}).value();
  require_heap_free(
      "SuperTwisting::step",
      heap_calls_per_step([&](int k, std::size_t i) { sink += sta.step(sig.y[i], k % 7 != 0); }, [&] { sta.reset(); }));

  auto eq = EquivalentControl<S, 2>::make(model).value();
  Vec<S, 2> xh(S(0.1), S(-0.2));
  require_heap_free("EquivalentControl::compute", heap_calls_per_step([&](int, std::size_t i) {
                      xh[0] = sig.u[i];
                      sink += eq.compute(sig.r[i], xh);
                    }));

  // The laws themselves, stepped with a hand-filled context.
  auto run_law = [&](const char* what, auto law) {
    require_heap_free(what, heap_calls_in([&] {
                        S u_prev = S(0);
                        for (int k = 0; k < steps; ++k) {
                          const std::size_t i = static_cast<std::size_t>(k) % table;
                          xh[1] = sig.u[(i + 3) % table];
                          const bool valid = i % 97 != 13;
                          const LawContext<S, 2> ctx{sig.r[i], valid ? sig.r[i] - sig.y[i] : S(0), sig.y[i], xh,
                                                     u_prev,   valid,                            k % 40 != 0};
                          u_prev = clamp(law.step(ctx), S(-4), S(4));
                          sink += u_prev;
                        }
                        law.reset();
                      }));
  };
  SlidingModeParams<S> smc;
  smc.switching = {S(9.5), S(1)};
  run_law("SlidingModeLaw (sign)", SlidingModeLaw<S, 2>::make(model, smc).value());
  smc.switching = {S(2), S(50)};
  run_law("SlidingModeLaw (boundary layer)", SlidingModeLaw<S, 2, Saturation>::make(model, smc).value());
  run_law("SlidingModeLaw (tanh)", SlidingModeLaw<S, 2, Tanh>::make(model, smc).value());
  run_law("SlidingModeLaw (boundary layer, third-order surface)",
          SlidingModeLaw<S, 2, Saturation, 3>::make(model, smc).value());
  VariableGainSmcParams<S> vg;
  vg.switching.gain_max = S(4);
  run_law("VariableGainSlidingModeLaw (nominal model)", VariableGainSlidingModeLaw<S, 2>::make(model, vg).value());
  run_law("VariableGainSlidingModeLaw (observer, time-varying layer)",
          VariableGainSlidingModeLaw<S, 2, TimeVaryingLayer, NominalObserver>::make(model, vg).value());
  SuperTwistingLawParams<S> st;
  st.switching.k1 = S(1e-3);
  st.switching.k2 = S(100);
  st.switching.integrator_limit = S(1);
  run_law("SuperTwistingLaw", SuperTwistingLaw<S, 2>::make(model, st).value());
  CHECK(std::isfinite(sink));
}

// ---- control/: observer-based controllers ----------------------------------------------------

TEMPLATE_TEST_CASE("control/: ObserverController compositions (the thesis's controller first) step without the heap",
                   "[guarantees][no_allocation][control]", float, double) {
  using S = TestType;
  INFO(scalar_name<S>());
  const Signals<S> sig;
  S sink = 0;
  const auto model = mou::delay_free_state_space<S>();
  const Vec<S, 2> L = observer_gain_from_s(model);
  auto obs = LuenbergerObserver<S, 2>::make(model, L).value();
  auto plant = DiscretePlant<S, 2>::make(model).value();

  auto run = [&](const char* what, auto c, auto& p) {
    require_heap_free(what, closed_loop_heap_calls(c, p, sig, sink));
    require_heap_free("ObserverController::reset", heap_calls_in([&] {
                        c.reset();
                        p.reset();
                      }));
  };

  // §4.3–4.4: observer (s = −5, −5), λ = 10, K = 9.5, sgn, ±4 V.
  SlidingModeParams<S> p;
  p.surface.lambda = S(10);
  p.switching.gain = S(9.5);
  run("thesis controller: observer + SMC (sgn, K = 9.5) + limits",
      make_observer_controller(obs, SlidingModeLaw<S, 2>::make(model, p).value(), mou::command_limits<S>()).value(),
      plant);
  p.switching = {S(2), S(50)};
  run("observer + boundary-layer SMC + limits + rate limit",
      make_observer_controller(obs, SlidingModeLaw<S, 2, Saturation>::make(model, p).value(), mou::command_limits<S>(),
                               S(0.5))
          .value(),
      plant);
  run("observer + tanh SMC + limits",
      make_observer_controller(obs, SlidingModeLaw<S, 2, Tanh>::make(model, p).value(), mou::command_limits<S>())
          .value(),
      plant);

  VariableGainSmcParams<S> vg;
  vg.surface.lambda = S(10);
  vg.switching.a = S(1.1);
  vg.switching.gain_max = S(4);
  run("observer + variable-gain SMC (nominal model) + limits",
      make_observer_controller(obs, VariableGainSlidingModeLaw<S, 2>::make(model, vg).value(), mou::command_limits<S>())
          .value(),
      plant);
  run("observer + variable-gain SMC (observer nominal, time-varying layer) + limits",
      make_observer_controller(
          obs, VariableGainSlidingModeLaw<S, 2, TimeVaryingLayer, NominalObserver>::make(model, vg).value(),
          mou::command_limits<S>())
          .value(),
      plant);

  SuperTwistingLawParams<S> st;
  st.switching.k1 = S(1e-3);
  st.switching.k2 = S(100);
  st.switching.integrator_limit = S(1);
  run("observer + super-twisting + limits",
      make_observer_controller(obs, SuperTwistingLaw<S, 2>::make(model, st).value(), mou::command_limits<S>()).value(),
      plant);

  // The faithful 5-state model with its 3-sample dead time (D = 0, horizon 3).
  const auto model5 = mou::faithful_state_space<S>();
  auto plant5 = DiscretePlant<S, 5>::make(model5).value();
  SlidingModeParams<S> p5;
  p5.switching = {S(0.5), S(50)};
  run("observer<5> + SMC + limits (dead time, horizon 3)",
      make_observer_controller<Sampling::command_first, 8>(
          LuenbergerObserver<S, 5>::make(model5, fast_gain(model5)).value(),
          SlidingModeLaw<S, 5, Saturation>::make(model5, p5).value(), mou::command_limits<S>())
          .value(),
      plant5);

  // measure_first: D = 0, current-form observer.
  const auto model0 = model_without_feedthrough<S>();
  auto plant0 = DiscretePlant<S, 2>::make(model0).value();
  SlidingModeParams<S> p0;
  p0.switching = {S(0.5), S(50)};
  run("measure_first: current observer + SMC + limits",
      make_observer_controller<Sampling::measure_first, 8>(
          LuenbergerObserver<S, 2, ObserverForm::current>::make(model0, fast_gain(model0, ObserverForm::current))
              .value(),
          SlidingModeLaw<S, 2, Saturation>::make(model0, p0).value(), mou::command_limits<S>())
          .value(),
      plant0);
  CHECK(std::isfinite(sink));
}

// ---- Run-time order: the capacity types (up_to<Max>) ------------------------------------------

TEMPLATE_TEST_CASE("Run-time order (up_to<Max>): plant, delayed plant, observer, laws and controller step without the heap",
                   "[guarantees][no_allocation][capacity]", float, double) {
  using S = TestType;
  INFO(scalar_name<S>());
  const Signals<S> sig;
  S sink = 0;
  // An identified Box-Jenkins plant part, nb = 2, nf = 2, nk = 2: 3 states, chosen at run time.
  const auto b = Polynomial<S>::make({S(0.05), S(0.03)}).value();
  const auto f = Polynomial<S>::make({S(1), S(-1.2), S(0.5)}).value();
  const S T = mou::sample_time_s<S>;
  const auto sys = realise_minimal<8>(b, f, 2, T).value();
  REQUIRE(sys.order() == 3);
  const auto L = place_observer_poles(sys, {0.3, 0.4, 0.5}).value();
  auto obs = LuenbergerObserver<S, up_to<8>>::make(sys, L).value();
  auto plant = DiscretePlant<S, up_to<8>>::make(sys).value();
  auto delayed = DelayedPlant<S, up_to<8>, 8>::make(realise<up_to<8>>(b, f, 2, T).value()).value();

  require_heap_free("DiscretePlant<up_to<8>>::step", heap_calls_per_step([&](int, std::size_t i) {
                      sink += plant.step(sig.u[i]);
                    }));
  require_heap_free("DelayedPlant<up_to<8>>::step", heap_calls_per_step([&](int, std::size_t i) {
                      sink += delayed.step(sig.u[i]);
                    }));
  require_heap_free("LuenbergerObserver<up_to<8>>: correct/predict, step, reset",
                    heap_calls_per_step(
                        [&](int k, std::size_t i) {
                          if (k % 2) {
                            obs.correct(sig.y_faulty[i]);
                            obs.predict(sig.u[i]);
                          } else {
                            obs.step(sig.u[i], sig.y_faulty[i]);
                          }
                          sink += obs.estimate()(0);
                        },
                        [&] { obs.reset(); }));

  auto run = [&](const char* what, auto c, auto& p) {
    require_heap_free(what, closed_loop_heap_calls(c, p, sig, sink));
    require_heap_free("ObserverController<up_to<8>>::reset", heap_calls_in([&] {
                        c.reset();
                        p.reset();
                      }));
  };
  SlidingModeParams<S> p;
  p.surface.sample_time = T;
  p.switching = {S(0.5), S(50)};
  run("up_to<8>: observer + boundary-layer SMC + limits (horizon 2)",
      make_observer_controller<Sampling::command_first, 8>(obs, SlidingModeLaw<S, up_to<8>, Saturation>::make(sys, p).value(),
                                                            mou::command_limits<S>())
          .value(),
      delayed);
  VariableGainSmcParams<S> vg;
  vg.surface.sample_time = T;
  vg.switching.sample_time = T;
  vg.switching.a = S(1.1);
  vg.switching.gain_max = S(4);
  run("up_to<8>: observer + variable-gain SMC (nominal model) + limits",
      make_observer_controller<Sampling::command_first, 8>(obs, VariableGainSlidingModeLaw<S, up_to<8>>::make(sys, vg).value(),
                                                            mou::command_limits<S>())
          .value(),
      delayed);
  SuperTwistingLawParams<S> st;
  st.surface.sample_time = T;
  st.switching.sample_time = T;
  st.switching.k1 = S(1e-3);
  st.switching.k2 = S(100);
  st.switching.integrator_limit = S(1);
  run("up_to<8>: observer + super-twisting + limits + rate limit",
      make_observer_controller<Sampling::command_first, 8>(obs, SuperTwistingLaw<S, up_to<8>>::make(sys, st).value(),
                                                            mou::command_limits<S>(), S(0.5))
          .value(),
      plant);
  CHECK(std::isfinite(sink));
}

// ---- ident/: streaming estimators ------------------------------------------------------------

TEMPLATE_TEST_CASE("ident/: StreamingArx::update and RecursiveLeastSquares::update never touch the heap",
                   "[guarantees][no_allocation][ident]", float, double) {
  using S = TestType;
  INFO(scalar_name<S>());
  const Signals<S> sig;

  // ARX(2, 3, nk = 3): the thesis's transfer-function structure; 1000 samples fold ~60 blocks.
  auto arx = ident::StreamingArx<S, 2, 3>::make(3).value();
  require_heap_free("StreamingArx<2,3>::update", heap_calls_per_step([&](int, std::size_t i) {
                      arx.update(sig.u[i], i % 97 == 13 ? sig.y_faulty[i] : sig.y[i]);  // gaps included
                    }));
  CHECK(arx.samples() > 900);
  CHECK(arx.rows() > 800);
  auto arx_i = ident::StreamingArx<S, 0, 5, true, 8, 4>::make(4).value();
  require_heap_free(
      "StreamingArx<0,5,intercept>::update and reset",
      heap_calls_per_step([&](int, std::size_t i) { arx_i.update(sig.u[i], sig.y[i]); }, [&] { arx_i.reset(); }));

  auto rls = ident::RecursiveLeastSquares<S, 4>::make({S(0.995), S(100), S(10)}).value();
  Vec<S, 4> phi = Vec<S, 4>::Zero();
  S sink = 0;
  require_heap_free("RecursiveLeastSquares<4>::update", heap_calls_per_step(
                                                            [&](int, std::size_t i) {
                                                              phi << sig.u[i], sig.u[(i + table - 1) % table],
                                                                  -sig.y[(i + table - 1) % table],
                                                                  i % 211 == 17 ? sig.r_faulty[i] : S(1);
                                                              sink += rls.update(phi, sig.y[i]);
                                                            },
                                                            [&] { rls.reset(); }));
  CHECK(std::isfinite(sink));
}
