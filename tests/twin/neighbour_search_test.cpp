// The polydisperse neighbour search (cell grid sized for small grains, big grains in every cell
// they overlap, Verlet skin) finds exactly the contacts of a brute-force O(N^2) search, for
// 1,000 to 10,000 grains at a 10:1 size ratio, before and after the grains have moved.
#include <algorithm>
#include <catch2/catch.hpp>

#include "aosat/twin/engine.hpp"
#include "polydisperse_support.hpp"

using namespace aosat::twin;

namespace {

std::vector<std::pair<GrainIndex, GrainIndex>> brute_force(const Engine& e) {
  std::vector<std::pair<GrainIndex, GrainIndex>> out;
  const auto& x = e.positions_B();
  const auto& r = e.radii_m();
  for (std::size_t i = 0; i < x.size(); ++i)
    for (std::size_t j = i + 1; j < x.size(); ++j) {
      const double rs = r[i] + r[j];
      if ((x[j] - x[i]).squaredNorm() < rs * rs) out.emplace_back(GrainIndex(i), GrainIndex(j));
    }
  return out;
}

}  // namespace

TEST_CASE("neighbour search equals brute force at a 10:1 size ratio", "[twin][neighbour]") {
  for (std::size_t n : {1000u, 4000u, 10000u}) {
    EngineDef def;
    Engine e(def);
    // Box sized so that a good fraction of grains overlap (dense, like a settled bed).
    const double side = 0.0035 * std::cbrt(double(n));
    const auto grains = test::polydisperse(n, 0.0005, {-side / 2, -side / 2, -side / 2},
                                           {side / 2, side / 2, side / 2}, 42 + n, 0.01);
    e.add_grains(grains);
    auto found = e.touching_pairs();
    auto truth = brute_force(e);
    INFO(n << " grains: " << truth.size() << " contacts");
    CHECK(truth.size() > n / 4);
    CHECK(found == truth);
    // Move: the Verlet list must still hold every contact after rebuilds on displacement.
    e.step(n > 5000 ? 40 : 200);
    found = e.touching_pairs();
    truth = brute_force(e);
    CHECK(found == truth);
    CHECK(e.stats().neighbour_rebuilds >= 1u);
  }
}
