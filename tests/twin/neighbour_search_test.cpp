// The polydisperse neighbour search (cell grid sized for small grains, big grains in every cell
// they overlap, Verlet skin) finds exactly the contacts of a brute-force O(N^2) search, for
// 1,000 to 10,000 grains at a 10:1 size ratio, before and after the grains have moved.
#include <algorithm>
#include <catch2/catch.hpp>

#include "aosat/twin/engine.hpp"
#include "polydisperse_support.hpp"

using namespace aosat::twin;

namespace {

// Overlapping pairs (i < j); removed grains and pairs of two frozen grains take no part.
std::vector<std::pair<GrainIndex, GrainIndex>> brute_force(const Engine& e) {
  std::vector<std::pair<GrainIndex, GrainIndex>> out;
  const auto& x = e.positions_B();
  const auto& r = e.radii_m();
  const auto& st = e.states();
  for (std::size_t i = 0; i < x.size(); ++i)
    for (std::size_t j = i + 1; j < x.size(); ++j) {
      if (st[i] == GrainState::removed || st[j] == GrainState::removed) continue;
      if (st[i] == GrainState::frozen && st[j] == GrainState::frozen) continue;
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

// The build runs in one parallel region (per-thread cell counts, prefix sums and list blocks):
// the same list on 1, 2 and 3 threads, with part of the grains frozen or removed (inactive grains
// in the middle of the thread blocks), equal to brute force.
TEST_CASE(
    "parallel neighbour build: same pairs on 1, 2 and 3 threads with frozen and removed grains",
    "[twin][neighbour]") {
  for (const OutsideRegion outside : {OutsideRegion::frozen, OutsideRegion::removed}) {
    const std::size_t n = 6000;
    const double side = 0.0035 * std::cbrt(double(n));
    const auto grains = test::polydisperse(n, 0.0005, {-side / 2, -side / 2, -side / 2},
                                           {side / 2, side / 2, side / 2}, 7, 0.01);
    std::vector<std::vector<std::pair<GrainIndex, GrainIndex>>> found;
    std::vector<std::size_t> candidates;
    for (int threads : {1, 2, 3}) {
      EngineDef def;
      def.threads = threads;
      def.active_region.enabled = true;
      def.active_region.min_B = Eigen::Vector3d(-1.0, -1.0, -1.0);
      def.active_region.max_B = Eigen::Vector3d(0.0, 1.0, 1.0);  // x <= 0 stays active
      def.active_region.outside = outside;
      Engine e(def);
      e.add_grains(grains);
      e.step(30);
      const auto truth = brute_force(e);
      found.push_back(e.touching_pairs());
      candidates.push_back(e.stats().candidate_pairs);
      INFO(threads << " threads, " << truth.size() << " contacts");
      CHECK(truth.size() > n / 8);
      CHECK(found.back() == truth);
      const auto& st = e.states();
      const auto inactive =
          std::count_if(st.begin(), st.end(), [](GrainState s) { return s != GrainState::active; });
      CHECK(inactive > std::ptrdiff_t(n / 4));
    }
    CHECK(found[1] == found[0]);
    CHECK(found[2] == found[0]);
    CHECK(candidates[1] == candidates[0]);
    CHECK(candidates[2] == candidates[0]);
  }
}
