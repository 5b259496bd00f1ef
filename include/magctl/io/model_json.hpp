#pragma once
/// \file io/model_json.hpp
/// Identified models as JSON (nlohmann/json): the model keys of magctl-identify's --json
/// output (docs/tools.md, "Output"), so a tool's output is a model file and a model file is
/// what the tool writes. Opt-in and offline: it allocates, and no core header includes it.
///
///     nlohmann::json            model_to_json(model)
///     Result<IdentifiedModel>   model_from_json(json, source)
///     Result<IdentifiedModel>   parse_model_json(text, source)
///     Result<IdentifiedModel>   load_model(path)
///     Status                    save_model(path, model)
///
/// The keys (a model file may hold others — a tool's fit statistics — which are ignored):
/// | key          | JSON                          | meaning                                        |
/// |--------------|-------------------------------|------------------------------------------------|
/// | model        | "fir" "arx" "armax" "oe" "bj" | `ident::ModelKind`                             |
/// | a b c d f    | arrays of numbers             | A, B, C, D, F coefficients, leading first; A, C, D, F monic ([1.0] when the kind has no such polynomial); b = [] for a model without input (ARIMA, `ident::fit_arima`: kind bj, B = 0) |
/// | nk           | integer 0..ident::max_dead_time | dead time in samples                         |
/// | diff         | integer 0..2                  | differencing order d (ARIMAX)                  |
/// | intercept    | number or null                | the estimated constant; null: not estimated    |
/// | sample_time  | number > 0 or null (optional) | seconds per sample; null or absent: unknown    |
/// | std_errors   | p numbers ≥ 0 or null (opt.)  | of θ = [a1.., b0.., c1.., d1.., f1.., intercept?] |
/// | covariance   | p arrays of p numbers or null | cov θ̂, rows in θ's order                       |
/// with p = na + nb + nc + nd + nf (+1 with an intercept; nb = 0 without input). Numbers are written in the
/// shortest form that reads back to the same double (nlohmann's round-trip formatting), so
/// save then load is bit-exact.
///
/// Loading checks everything and names the JSON location (RFC 6901 pointer) of the first
/// problem, e.g. "model.json: /b/2: expected a finite number, got string": missing keys, wrong
/// types, non-finite numbers, a leading A/C/D/F coefficient other than 1, polynomials the kind
/// does not have, sizes beyond a `PolyModel`'s capacity, orders out of range, std_errors or
/// covariance sizes that disagree with p, a negative variance. JSON syntax errors name the
/// line and column. Errors are `parse_error` (content) or `io_error` (the file).

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "magctl/core/error.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/model/polynomial.hpp"

namespace magctl::io {

/// Largest differencing order a model file may hold.
inline constexpr int max_model_diff = 2;

/// An identified model with what is known of it beyond its coefficients.
struct IdentifiedModel {
  ident::PolyModel<double> model;
  /// No input (ARIMA, `ident::fit_arima`): B = 0 is not a parameter, "b" is []. Kind bj.
  bool no_input = false;
  bool intercept_estimated = false;   ///< "intercept" is a number (else null, and model.intercept = 0)
  std::optional<double> sample_time;  ///< seconds per sample, if known
  std::vector<double> std_errors;     ///< p values, or empty: unknown
  Eigen::MatrixXd covariance;         ///< p × p, or 0 × 0: unknown
};

/// Which polynomials a model kind has besides B.
struct KindPolynomials {
  bool a, c, d, f;
};
[[nodiscard]] constexpr KindPolynomials polynomials_of(ident::ModelKind k) noexcept {
  using ident::ModelKind;
  switch (k) {  // no default: a new kind must say which polynomials it has
    case ModelKind::fir: return {false, false, false, false};
    case ModelKind::arx: return {true, false, false, false};
    case ModelKind::armax: return {true, true, false, false};
    case ModelKind::oe: return {false, false, false, true};
    case ModelKind::bj: return {false, true, true, true};
  }
  return {true, true, true, true};
}

/// Number of parameters p of θ (table above).
[[nodiscard]] inline int parameter_count(const IdentifiedModel& m) noexcept {
  const auto& p = m.model;
  return p.a.order() + (m.no_input ? 0 : static_cast<int>(p.b.size())) + p.c.order() + p.d.order() + p.f.order() +
         (m.intercept_estimated ? 1 : 0);
}

namespace detail {

inline nlohmann::json coefficients(const Polynomial<double>& p) {
  nlohmann::json a = nlohmann::json::array();
  for (Index i = 0; i < p.size(); ++i) a.push_back(p[i]);
  return a;
}

inline const char* type_name(const nlohmann::json& j) noexcept {
  if (j.is_number_integer()) return "integer";
  return j.type_name();
}

/// Reads the model keys of `j`; errors name `source` and the JSON pointer.
class ModelReader {
 public:
  explicit ModelReader(std::string_view source) : source_(source) {}

  Error fail(const std::string& pointer, std::string_view what) const {
    return make_error(ErrorCode::parse_error, source_, ": ", pointer.empty() ? "/" : pointer, ": ", what);
  }

  Result<const nlohmann::json*> member(const nlohmann::json& obj, const char* key, bool required) const {
    const auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) return fail("/" + std::string(key), "missing (a model file needs it)");
      return static_cast<const nlohmann::json*>(nullptr);
    }
    return &*it;
  }

  Result<double> number(const nlohmann::json& j, const std::string& pointer) const {
    if (!j.is_number()) return fail(pointer, std::string("expected a finite number, got ") + type_name(j));
    const double v = j.get<double>();
    if (!std::isfinite(v)) return fail(pointer, "expected a finite number");
    return v;
  }

  Result<int> integer(const nlohmann::json& j, const std::string& pointer, int lo, int hi) const {
    if (!j.is_number_integer())
      return fail(pointer, std::string("expected an integer, got ") + (j.is_number() ? "a fraction" : type_name(j)));
    const bool neg = j.is_number_unsigned() ? false : j.get<std::int64_t>() < 0;
    const auto mag = neg ? std::uint64_t(0) : j.get<std::uint64_t>();
    if (neg || mag < std::uint64_t(lo) || mag > std::uint64_t(hi))
      return fail(pointer, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return static_cast<int>(mag);
  }

  Result<std::vector<double>> numbers(const nlohmann::json& j, const std::string& pointer) const {
    if (!j.is_array()) return fail(pointer, std::string("expected an array of numbers, got ") + type_name(j));
    std::vector<double> v;
    v.reserve(j.size());
    for (std::size_t i = 0; i < j.size(); ++i) {
      auto x = number(j[i], pointer + "/" + std::to_string(i));
      if (!x.ok()) return x.error();
      v.push_back(*x);
    }
    return v;
  }

  /// A polynomial: B any non-empty list; A, C, D, F monic, and [1] when the kind lacks it.
  Result<Polynomial<double>> polynomial(const nlohmann::json& obj, const char* key, bool monic, bool present,
                                        std::string_view kind) const {
    auto j = member(obj, key, true);
    if (!j.ok()) return j.error();
    const std::string pointer = "/" + std::string(key);
    auto v = numbers(**j, pointer);
    if (!v.ok()) return v.error();
    if (v->empty()) return fail(pointer, "empty (a polynomial has at least its leading coefficient)");
    if (v->size() > std::size_t(default_max_coeffs))
      return fail(pointer, std::to_string(v->size()) + " coefficients; a model polynomial holds at most " +
                               std::to_string(default_max_coeffs));
    if (monic && (*v)[0] != 1.0) return fail(pointer + "/0", "the leading coefficient of a monic polynomial must be 1");
    if (monic && !present && v->size() != 1)
      return fail(pointer, "a " + std::string(kind) + " model has no " + std::string(1, char(key[0] - 'a' + 'A')) +
                               " polynomial: expected [1.0]");
    auto p = Polynomial<double>::make(std::span<const double>(*v));
    if (!p.ok()) return fail(pointer, p.error().what());
    return p.value();
  }

 private:
  std::string source_;
};

/// Records where a JSON text stops being JSON (nlohmann's SAX interface, which reports the
/// byte position without exceptions).
struct SyntaxCheck final : nlohmann::json_sax<nlohmann::json> {
  std::optional<std::size_t> error_at;
  std::string message;
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return true; }
  bool key(string_t&) override { return true; }
  bool end_object() override { return true; }
  bool start_array(std::size_t) override { return true; }
  bool end_array() override { return true; }
  bool parse_error(std::size_t position, const std::string& last_token, const nlohmann::detail::exception&) override {
    // nlohmann's position counts the bytes read: the last one read is the offending one.
    error_at = position > 0 ? position - 1 : 0;
    const std::size_t keep = 24;
    message = "unexpected '";
    message += last_token.size() > keep ? last_token.substr(last_token.size() - keep) : last_token;
    message += "'";
    return false;
  }
};

}  // namespace detail

/// The model keys (file comment) of `m`.
[[nodiscard]] inline nlohmann::json model_to_json(const IdentifiedModel& m) {
  const auto& p = m.model;
  nlohmann::json j;
  j["model"] = std::string(ident::to_string(p.kind));
  j["a"] = detail::coefficients(p.a);
  j["b"] = m.no_input ? nlohmann::json::array() : detail::coefficients(p.b);
  j["c"] = detail::coefficients(p.c);
  j["d"] = detail::coefficients(p.d);
  j["f"] = detail::coefficients(p.f);
  j["nk"] = p.nk;
  j["diff"] = p.diff;
  j["intercept"] = m.intercept_estimated ? nlohmann::json(p.intercept) : nlohmann::json();
  j["sample_time"] = m.sample_time ? nlohmann::json(*m.sample_time) : nlohmann::json();
  j["std_errors"] = m.std_errors.empty() ? nlohmann::json() : nlohmann::json(m.std_errors);
  if (m.covariance.size() == 0) {
    j["covariance"] = nullptr;
  } else {
    nlohmann::json rows = nlohmann::json::array();
    for (Index r = 0; r < m.covariance.rows(); ++r) {
      nlohmann::json row = nlohmann::json::array();
      for (Index c = 0; c < m.covariance.cols(); ++c) row.push_back(m.covariance(r, c));
      rows.push_back(std::move(row));
    }
    j["covariance"] = std::move(rows);
  }
  return j;
}

/// Reads and checks the model keys of `j` (file comment); `source` names it in messages.
[[nodiscard]] inline Result<IdentifiedModel> model_from_json(const nlohmann::json& j, std::string_view source) {
  const detail::ModelReader in(source);
  if (!j.is_object()) return in.fail("", std::string("expected an object, got ") + detail::type_name(j));
  IdentifiedModel out;
  auto& m = out.model;

  auto kind = in.member(j, "model", true);
  if (!kind.ok()) return kind.error();
  bool known = false;
  if ((*kind)->is_string()) {
    const auto& name = (*kind)->get_ref<const std::string&>();
    // Every kind to_string names (it answers "?" past the last).
    for (int k = 0; ident::to_string(static_cast<ident::ModelKind>(k)) != "?"; ++k)
      if (ident::to_string(static_cast<ident::ModelKind>(k)) == name) {
        m.kind = static_cast<ident::ModelKind>(k);
        known = true;
      }
  }
  if (!known) return in.fail("/model", "expected one of \"fir\", \"arx\", \"armax\", \"oe\", \"bj\"");
  const auto has = polynomials_of(m.kind);
  const std::string_view kind_name = ident::to_string(m.kind);

  auto a = in.polynomial(j, "a", true, has.a, kind_name);
  if (!a.ok()) return a.error();
  // "b": [] is a model without input (ARIMA): B = 0, kind bj.
  if (auto bj = in.member(j, "b", true); bj.ok() && (*bj)->is_array() && (*bj)->empty()) {
    if (m.kind != ident::ModelKind::bj)
      return in.fail("/b", "empty: only a bj model may have no input (an ARIMA model, B = 0)");
    out.no_input = true;
  }
  auto b = out.no_input ? Result<Polynomial<double>>(Polynomial<double>::make({0.0}).value())
                        : in.polynomial(j, "b", false, true, kind_name);
  if (!b.ok()) return b.error();
  auto c = in.polynomial(j, "c", true, has.c, kind_name);
  if (!c.ok()) return c.error();
  auto d = in.polynomial(j, "d", true, has.d, kind_name);
  if (!d.ok()) return d.error();
  auto f = in.polynomial(j, "f", true, has.f, kind_name);
  if (!f.ok()) return f.error();
  m.a = *a;
  m.b = *b;
  m.c = *c;
  m.d = *d;
  m.f = *f;

  auto nk = in.member(j, "nk", true);
  if (!nk.ok()) return nk.error();
  auto nkv = in.integer(**nk, "/nk", 0, ident::max_dead_time);
  if (!nkv.ok()) return nkv.error();
  m.nk = *nkv;
  auto diff = in.member(j, "diff", true);
  if (!diff.ok()) return diff.error();
  auto diffv = in.integer(**diff, "/diff", 0, max_model_diff);
  if (!diffv.ok()) return diffv.error();
  m.diff = *diffv;

  auto intercept = in.member(j, "intercept", true);
  if (!intercept.ok()) return intercept.error();
  if (!(*intercept)->is_null()) {
    auto v = in.number(**intercept, "/intercept");
    if (!v.ok()) return v.error();
    m.intercept = *v;
    out.intercept_estimated = true;
  }

  auto ts = in.member(j, "sample_time", false);
  if (!ts.ok()) return ts.error();
  if (*ts != nullptr && !(*ts)->is_null()) {
    auto v = in.number(**ts, "/sample_time");
    if (!v.ok()) return v.error();
    if (!(*v > 0.0)) return in.fail("/sample_time", "must be > 0 (seconds per sample)");
    out.sample_time = *v;
  }

  const int p = parameter_count(out);
  const std::string p_text = std::to_string(p) + " (the parameters of this model: na + nb + nc + nd + nf" +
                             (out.intercept_estimated ? " + 1 for the intercept)" : ")");
  auto se = in.member(j, "std_errors", false);
  if (!se.ok()) return se.error();
  if (*se != nullptr && !(*se)->is_null()) {
    auto v = in.numbers(**se, "/std_errors");
    if (!v.ok()) return v.error();
    if (v->size() != std::size_t(p)) return in.fail("/std_errors", std::to_string(v->size()) + " values, expected " + p_text);
    for (std::size_t i = 0; i < v->size(); ++i)
      if ((*v)[i] < 0.0) return in.fail("/std_errors/" + std::to_string(i), "a standard error must be >= 0");
    out.std_errors = std::move(v.value());
  }

  auto cov = in.member(j, "covariance", false);
  if (!cov.ok()) return cov.error();
  if (*cov != nullptr && !(*cov)->is_null()) {
    const auto& rows = **cov;
    if (!rows.is_array())
      return in.fail("/covariance", std::string("expected an array of rows, got ") + detail::type_name(rows));
    if (rows.size() != std::size_t(p))
      return in.fail("/covariance", std::to_string(rows.size()) + " rows, expected " + p_text);
    out.covariance.resize(p, p);
    for (int r = 0; r < p; ++r) {
      const std::string pointer = "/covariance/" + std::to_string(r);
      auto row = in.numbers(rows[std::size_t(r)], pointer);
      if (!row.ok()) return row.error();
      if (row->size() != std::size_t(p))
        return in.fail(pointer, std::to_string(row->size()) + " values, expected " + std::to_string(p));
      for (int c = 0; c < p; ++c) out.covariance(r, c) = (*row)[std::size_t(c)];
      if (out.covariance(r, r) < 0.0) return in.fail(pointer + "/" + std::to_string(r), "a variance must be >= 0");
    }
  }
  return out;
}

/// Parses JSON `text` and reads the model from it; syntax errors name line and column.
[[nodiscard]] inline Result<IdentifiedModel> parse_model_json(std::string_view text, std::string_view source) {
  detail::SyntaxCheck check;
  (void)nlohmann::json::sax_parse(text, &check);
  if (check.error_at) {
    const std::size_t at = *check.error_at;
    std::size_t line = 1, column = 1;
    for (std::size_t i = 0; i < at && i < text.size(); ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    return make_error(ErrorCode::parse_error, source, ":", line, ":", column, ": not valid JSON: ", check.message);
  }
  const auto j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return make_error(ErrorCode::parse_error, source, ": not valid JSON");
  return model_from_json(j, source);
}

/// Reads the model file at `path`.
[[nodiscard]] inline Result<IdentifiedModel> load_model(const std::string& path) {
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) return make_error(ErrorCode::io_error, path, ": cannot open for reading");
  std::string text;
  char block[4096];
  std::size_t got = 0;
  while ((got = std::fread(block, 1, sizeof block, file)) > 0) text.append(block, got);
  const bool failed = std::ferror(file) != 0;
  std::fclose(file);
  if (failed) return make_error(ErrorCode::io_error, path, ": read failed");
  return parse_model_json(text, path);
}

/// Writes `m` to `path` as an indented JSON object (model keys only).
[[nodiscard]] inline Status save_model(const std::string& path, const IdentifiedModel& m) {
  const std::string text = model_to_json(m).dump(2) + "\n";
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (file == nullptr) return make_error(ErrorCode::io_error, path, ": cannot open for writing");
  const bool wrote = std::fwrite(text.data(), 1, text.size(), file) == text.size();
  const bool closed = std::fclose(file) == 0;
  if (!wrote || !closed) return make_error(ErrorCode::io_error, path, ": write failed");
  return {};
}

}  // namespace magctl::io
