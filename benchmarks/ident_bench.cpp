// Identification benchmarks: ARX(na = 2, nb = 3, nk = 3) with intercept, double (p = 6).
//
//   streaming QR update (ns/sample)   vs  one-pass normal-equation accumulation (ΦᵀΦ, Φᵀy)
//   batch fit_arx of 10⁵ / 10⁶ rows   vs  Eigen BDCSVD (and HouseholderQR) of the same regressor
//   RLS update, both forms, double and float (ns/sample) vs textbook covariance-form RLS
//
// Every figure has its baseline in the same run (timings on shared VMs are noisy). Build with
// the "bench" preset (-O3 -DNDEBUG -march=x86-64-v3) and run
//   ./build-bench/benchmarks/bench_ident
// The ns/sample counters are kIsRate|kInvert: seconds per sample, printed with an "ns" suffix.

#include <benchmark/benchmark.h>

#include <cstddef>
#include <random>
#include <span>
#include <vector>

#include <Eigen/Dense>

#include "magctl/ident/arx.hpp"
#include "magctl/ident/rls.hpp"
#include "magctl/ident/streaming_arx.hpp"

namespace {

using magctl::Index;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

struct Record {
  std::vector<double> u, y;
};

/// y(t) = 1.5 y(t−1) − 0.7 y(t−2) + u(t−3) + 0.5 u(t−4) − 0.25 u(t−5) + 0.5 + e(t).
Record make_record(std::size_t n) {
  std::mt19937_64 gen(2024);
  std::normal_distribution<double> nd(0.0, 1.0);
  Record r;
  r.u.resize(n);
  r.y.assign(n, 0.0);
  for (auto& x : r.u) x = nd(gen);
  for (std::size_t t = 0; t < n; ++t) {
    double v = 0.5 + 0.05 * nd(gen);
    if (t >= 1) v += 1.5 * r.y[t - 1];
    if (t >= 2) v -= 0.7 * r.y[t - 2];
    if (t >= 3) v += r.u[t - 3];
    if (t >= 4) v += 0.5 * r.u[t - 4];
    if (t >= 5) v -= 0.25 * r.u[t - 5];
    r.y[t] = v;
  }
  return r;
}

const Record& stream_record() {
  static const Record r = make_record(1 << 16);
  return r;
}

constexpr std::size_t chunk = 4096;  // samples per benchmark iteration in the per-sample benchmarks

void per_sample_counters(benchmark::State& state) {
  const auto samples = static_cast<double>(state.iterations() * chunk);
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(chunk));
  state.counters["per_sample"] = benchmark::Counter(samples, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

template <int Block>
void BM_StreamingArxUpdate(benchmark::State& state) {
  const Record& r = stream_record();
  auto est = magctl::ident::StreamingArx<double, 2, 3, true, 16, Block>::make(3).value();
  std::size_t pos = 0;
  for (auto _ : state) {
    const double* u = r.u.data() + pos;
    const double* y = r.y.data() + pos;
    for (std::size_t i = 0; i < chunk; ++i) est.update(u[i], y[i]);
    benchmark::DoNotOptimize(est.factor().data());
    benchmark::ClobberMemory();
    pos = (pos + chunk) % r.u.size();
  }
  per_sample_counters(state);
  // The estimator's whole memory: a fixed-size object (update() never allocates, see
  // tests/ident/streaming_arx_test.cpp), the same for 10³ or 10⁹ samples.
  state.counters["object_bytes"] = static_cast<double>(sizeof(est));
  auto fit = est.solve();  // the state was live all along
  benchmark::DoNotOptimize(fit.ok());
}
BENCHMARK_TEMPLATE(BM_StreamingArxUpdate, 8);
BENCHMARK_TEMPLATE(BM_StreamingArxUpdate, 16);
BENCHMARK_TEMPLATE(BM_StreamingArxUpdate, 32);
BENCHMARK_TEMPLATE(BM_StreamingArxUpdate, 64);

/// Baseline: the one-pass normal-equation accumulation ΦᵀΦ += φφᵀ, Φᵀy += φ y per sample
/// (what the thesis's eq. 3.5 needs). φ is read straight from the record and two sets of
/// accumulators (even/odd samples) hide the FMA latency: a fast baseline, not a straw man.
void BM_NormalEquationAccumulate(benchmark::State& state) {
  const Record& r = stream_record();
  Mat6 ata[2] = {Mat6::Zero(), Mat6::Zero()};
  Vec6 aty[2] = {Vec6::Zero(), Vec6::Zero()};
  std::size_t pos = 0;
  for (auto _ : state) {
    const double* u = r.u.data() + pos;
    const double* y = r.y.data() + pos;
    const std::size_t start = pos == 0 ? 5 : 0;  // the first row needs 5 samples of history
    for (std::size_t i = start; i < chunk; ++i) {
      Vec6 phi;
      phi << -y[i - 1], -y[i - 2], u[i - 3], u[i - 4], u[i - 5], 1.0;
      ata[i & 1].noalias() += phi * phi.transpose();
      aty[i & 1].noalias() += phi * y[i];
    }
    benchmark::DoNotOptimize(ata[0].data());
    benchmark::DoNotOptimize(ata[1].data());
    benchmark::DoNotOptimize(aty[0].data());
    benchmark::DoNotOptimize(aty[1].data());
    benchmark::ClobberMemory();
    pos = (pos + chunk) % r.u.size();
  }
  per_sample_counters(state);
}
BENCHMARK(BM_NormalEquationAccumulate);

const Record& batch_record(std::size_t n) {
  static const Record small = make_record(100'000);
  static const Record large = make_record(1'000'000);
  return n <= 100'000 ? small : large;
}

void BM_BatchFitArx(benchmark::State& state) {
  const Record& r = batch_record(static_cast<std::size_t>(state.range(0)));
  const std::span<const double> u(r.u), y(r.y);
  for (auto _ : state) {
    auto fit = magctl::ident::fit_arx<double>(u, y, {2, 3, 3, true});
    benchmark::DoNotOptimize(fit);
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_BatchFitArx)->Arg(100'000)->Arg(1'000'000)->Unit(benchmark::kMillisecond);

/// The full N×6 regressor, formed once outside the timed loop (so the baselines below are
/// timed on the solve alone — a conservative comparison for fit_arx, which is timed whole).
void form_regressor(const Record& r, Eigen::MatrixXd& phi, Eigen::VectorXd& target) {
  const Index t0 = 5;
  const Index n = static_cast<Index>(r.u.size());
  phi.resize(n - t0, 6);
  target.resize(n - t0);
  for (Index t = t0; t < n; ++t) {
    const auto s = static_cast<std::size_t>(t);
    phi.row(t - t0) << -r.y[s - 1], -r.y[s - 2], r.u[s - 3], r.u[s - 4], r.u[s - 5], 1.0;
    target[t - t0] = r.y[s];
  }
}

void BM_BdcsvdLeastSquares(benchmark::State& state) {
  Eigen::MatrixXd phi;
  Eigen::VectorXd target;
  form_regressor(batch_record(static_cast<std::size_t>(state.range(0))), phi, target);
  for (auto _ : state) {
    Eigen::BDCSVD<Eigen::MatrixXd> svd(phi, Eigen::ComputeThinU | Eigen::ComputeThinV);
    Eigen::VectorXd theta = svd.solve(target);
    benchmark::DoNotOptimize(theta.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_BdcsvdLeastSquares)->Arg(100'000)->Arg(1'000'000)->Unit(benchmark::kMillisecond);

void BM_EigenHouseholderQr(benchmark::State& state) {
  Eigen::MatrixXd phi;
  Eigen::VectorXd target;
  form_regressor(batch_record(static_cast<std::size_t>(state.range(0))), phi, target);
  for (auto _ : state) {
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(phi);
    Eigen::VectorXd theta = qr.solve(target);
    benchmark::DoNotOptimize(theta.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_EigenHouseholderQr)->Arg(100'000)->Arg(1'000'000)->Unit(benchmark::kMillisecond);

template <class S>
const std::vector<S>& stream_signal(bool output) {
  static const std::vector<S> u(stream_record().u.begin(), stream_record().u.end());
  static const std::vector<S> y(stream_record().y.begin(), stream_record().y.end());
  return output ? y : u;
}

/// RLS in the scalar S and form Form (ident/rls.hpp), λ = 0.999, δ = 100, trace bound at the
/// initial trace, on the ARX(2, 3, 3) + intercept regressors of the record. The estimator is
/// made once and lives across iterations; each a-priori error goes through DoNotOptimize.
template <class S, class Form>
void BM_RlsUpdate(benchmark::State& state) {
  using Rls = magctl::ident::RecursiveLeastSquares<S, 6, Form>;
  const std::vector<S>& ur = stream_signal<S>(false);
  const std::vector<S>& yr = stream_signal<S>(true);
  auto rls = Rls::make({S(0.999), S(100), S(1)}).value();
  S y1 = 0, y2 = 0, u1 = 0, u2 = 0, u3 = 0, u4 = 0, u5 = 0;
  std::size_t pos = 0;
  for (auto _ : state) {
    const S* u = ur.data() + pos;
    const S* y = yr.data() + pos;
    for (std::size_t i = 0; i < chunk; ++i) {
      typename Rls::Vector phi;
      phi << -y1, -y2, u3, u4, u5, S(1);
      benchmark::DoNotOptimize(rls.update(phi, y[i]));
      y2 = y1;
      y1 = y[i];
      u5 = u4;
      u4 = u3;
      u3 = u2;
      u2 = u1;
      u1 = u[i];
    }
    benchmark::DoNotOptimize(rls.theta().data());
    benchmark::ClobberMemory();
    pos = (pos + chunk) % ur.size();
  }
  per_sample_counters(state);
  state.counters["object_bytes"] = static_cast<double>(sizeof(rls));
}
BENCHMARK_TEMPLATE(BM_RlsUpdate, double, magctl::ident::CovarianceForm);   // the default for double
BENCHMARK_TEMPLATE(BM_RlsUpdate, double, magctl::ident::SquareRootForm);
BENCHMARK_TEMPLATE(BM_RlsUpdate, float, magctl::ident::SquareRootForm);    // the default for float
BENCHMARK_TEMPLATE(BM_RlsUpdate, float, magctl::ident::CovarianceForm);

/// Baseline: textbook covariance-form RLS, P ← (P − g gᵀ/α)/λ with g = Pφ (no symmetry,
/// definiteness, finiteness or wind-up guard), its state local to the loop — what the
/// library's forms are measured against.
template <class S>
void BM_RlsConventionalBaseline(benchmark::State& state) {
  using V = Eigen::Matrix<S, 6, 1>;
  using M = Eigen::Matrix<S, 6, 6>;
  const std::vector<S>& ur = stream_signal<S>(false);
  const std::vector<S>& yr = stream_signal<S>(true);
  const S lambda = S(0.999);
  M p = M::Identity() * S(100);
  V theta = V::Zero();
  S y1 = 0, y2 = 0, u1 = 0, u2 = 0, u3 = 0, u4 = 0, u5 = 0;
  std::size_t pos = 0;
  for (auto _ : state) {
    const S* u = ur.data() + pos;
    const S* y = yr.data() + pos;
    for (std::size_t i = 0; i < chunk; ++i) {
      V phi;
      phi << -y1, -y2, u3, u4, u5, S(1);
      const V g = p * phi;
      const S alpha = lambda + phi.dot(g);
      const S e = y[i] - phi.dot(theta);
      theta.noalias() += g * (e / alpha);
      p.noalias() -= (g / alpha) * g.transpose();
      p *= S(1) / lambda;
      y2 = y1;
      y1 = y[i];
      u5 = u4;
      u4 = u3;
      u3 = u2;
      u2 = u1;
      u1 = u[i];
    }
    benchmark::DoNotOptimize(theta.data());
    benchmark::DoNotOptimize(p.data());
    benchmark::ClobberMemory();
    pos = (pos + chunk) % ur.size();
  }
  per_sample_counters(state);
}
BENCHMARK_TEMPLATE(BM_RlsConventionalBaseline, double);
BENCHMARK_TEMPLATE(BM_RlsConventionalBaseline, float);

}  // namespace

BENCHMARK_MAIN();
