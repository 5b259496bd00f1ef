// Order selection over prediction-error orders (ident/pem_order_selection.hpp) and the
// grid-edge flag of both selectors, on records whose true order is known.

#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "magctl/ident/order_selection.hpp"
#include "magctl/ident/pem_order_selection.hpp"
#include "support/check.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

TEST_CASE("select_pem_orders finds the true OE order by BIC and by held-out fit", "[ident][selection][pem]") {
  // oe_record: y = (0.5 q⁻¹ + 0.3 q⁻²)/(1 − 1.5 q⁻¹ + 0.7 q⁻²) u + e: nb = 2, nf = 2, nk = 1.
  const auto r = oe_record(5, 1500, 0.3);
  PemOrderGrid grid;  // nb 1..3, nf 1..3, nk 1
  for (const auto criterion : {OrderCriterion::bic, OrderCriterion::validation_fit}) {
    INFO(to_string(criterion));
    OrderSelectionOptions opt;
    opt.criterion = criterion;
    const auto sel = select_pem_orders<double>(r.u, r.y, grid, opt);
    REQUIRE(sel.ok());
    CHECK(sel->candidates.size() == 9);
    CHECK(sel->best.nb == 2);
    CHECK(sel->best.nf == 2);
    CHECK_FALSE(sel->on_grid_edge);
    CHECK(sel->edge.empty());
  }
  // A grid that stops at the true order: the winner is on its edge, and the flag says which.
  grid.nb_max = 2;
  grid.nf_min = 0;
  grid.nf_max = 2;
  const auto edge = select_pem_orders<double>(r.u, r.y, grid, {OrderCriterion::bic});
  REQUIRE(edge.ok());
  CHECK(edge->best.nf == 2);
  CHECK(edge->on_grid_edge);
  CHECK(edge->edge.find("nf = 2 is the largest searched") != std::string::npos);
}

TEST_CASE("select_pem_orders finds the true ARMAX order (na, nc) by BIC", "[ident][selection][pem]") {
  // y = 1.5 y(t−1) − 0.7 y(t−2) + u(t−1) + 0.5 u(t−2) + e − 0.6 e(t−1): na = 2, nb = 2, nc = 1.
  const std::size_t n = 2000;
  const auto u = white(n, 1.0, 121), e = white(n, 0.5, 122);
  std::vector<double> y(n, 0.0);
  for (std::size_t t = 0; t < n; ++t) {
    double s = e[t];
    if (t >= 1) s += 1.5 * y[t - 1] + u[t - 1] - 0.6 * e[t - 1];
    if (t >= 2) s += -0.7 * y[t - 2] + 0.5 * u[t - 2];
    y[t] = s;
  }
  PemOrderGrid grid;
  grid.na_min = 1;
  grid.na_max = 3;
  grid.nb_min = grid.nb_max = 2;
  grid.nc_min = 0;
  grid.nc_max = 2;
  grid.nf_min = grid.nf_max = 0;
  const auto sel = select_pem_orders<double>(u, y, grid, {OrderCriterion::bic});
  REQUIRE(sel.ok());
  CHECK(sel->best.na == 2);
  CHECK(sel->best.nc == 1);
  CHECK_FALSE(sel->on_grid_edge);
  // The table holds every candidate, and the winner's BIC is the smallest of those fitted.
  REQUIRE(sel->candidates.size() == 9);
  for (const auto& c : sel->candidates)
    if (c.ok) CHECK(c.bic >= sel->candidates[sel->best_index].bic);
}

TEST_CASE("select_pem_orders refuses a bad grid", "[ident][selection][pem][bad-input]") {
  const auto r = oe_record(6, 300, 0.3);
  PemOrderGrid grid;
  grid.nb_min = 0;
  CHECK(select_pem_orders<double>(r.u, r.y, grid).error().code == ErrorCode::invalid_argument);
  grid = {};
  grid.nf_max = 0;  // nf_min = 1 > nf_max
  CHECK(select_pem_orders<double>(r.u, r.y, grid).error().code == ErrorCode::invalid_argument);
  grid = {};
  grid.nb_max = 24;
  grid.nf_max = 23;
  grid.nk_max = 10;  // 24 · 23 · 10 candidates
  CHECK(select_pem_orders<double>(r.u, r.y, grid).error().code == ErrorCode::invalid_argument);
}

TEST_CASE("select_arx_orders flags a winner on the edge of its grid", "[ident][selection]") {
  // ARX(2, 2, 1): y = 1.5 y(t−1) − 0.7 y(t−2) + u(t−1) + 0.5 u(t−2) + e.
  const auto u = white(3000, 1.0, 123);
  const auto y = simulate_arx(u, {-1.5, 0.7}, {1.0, 0.5}, 1, 0.0, white(3000, 0.3, 124));
  OrderSelectionOptions bic{OrderCriterion::bic};
  const auto inside = select_arx_orders<double>(u, y, ArxOrderGrid{0, 4, 1, 4, 0, 3}, bic);
  REQUIRE(inside.ok());
  CHECK(inside->best.na == 2);
  CHECK(inside->best.nb == 2);
  CHECK(inside->best.nk == 1);
  CHECK_FALSE(inside->on_grid_edge);
  const auto cut = select_arx_orders<double>(u, y, ArxOrderGrid{0, 1, 1, 4, 0, 3}, bic);
  REQUIRE(cut.ok());
  CHECK(cut->best.na == 1);
  CHECK(cut->on_grid_edge);
  CHECK(cut->edge.find("na = 1 is the largest searched") != std::string::npos);
  // A lower edge above the natural minimum counts too: nk searched from 1 only.
  const auto low = select_arx_orders<double>(u, y, ArxOrderGrid{0, 4, 1, 4, 1, 3}, bic);
  REQUIRE(low.ok());
  CHECK(low->best.nk == 1);
  CHECK(low->on_grid_edge);
  CHECK(low->edge.find("nk = 1 is the smallest searched") != std::string::npos);
}
