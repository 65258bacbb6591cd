// Determinism: forces are gathered per grain in a fixed order, so a run gives the same state hash
// on 1, 2 and 3 threads, and when the OpenMP runtime grants
// fewer threads than asked; and serialize / deserialize restarts
// bit-identically (contact history included). Corrupt state bytes are refused with a message.
#include <omp.h>

#include <catch2/catch.hpp>

#include "aosat/geometry/geometry.hpp"
#include "aosat/twin/chamber.hpp"
#include "aosat/twin/engine.hpp"
#include "polydisperse_support.hpp"

using namespace aosat::twin;

namespace {

EngineDef bed_def(int threads) {
  EngineDef def;
  def.materials[0].surface_energy_j_m2 = 0.01;
  def.spin = SpinStateSeries::constant_rpm(3.0, Eigen::Vector3d::UnitX());
  add_chamber_walls(def, aosat::geometry::nominal_laboratory(), 0);
  def.threads = threads;
  return def;
}

// 2500 grains: above the size where the loops go parallel (kParallelMin = 2048).
Engine make_bed(int threads, std::size_t n = 2500) {
  Engine e(bed_def(threads));
  e.add_grains(test::polydisperse(n, 0.001, {-0.1, -0.1, -0.16}, {0.1, 0.1, -0.11}, 7, 0.02));
  return e;
}

}  // namespace

TEST_CASE("same state hash on 1, 2 and 3 threads", "[twin][determinism]") {
  Engine a = make_bed(1);
  Engine b = make_bed(2);
  // 3 threads: a middle block sends j sides both to an earlier and to a later block (the thread
  // blocks also move with the measured times, which must not change a bit)
  Engine d = make_bed(3);
  a.step(100);
  b.step(100);
  d.step(100);
  CHECK(a.stats().touching_pairs > 100u);
  CHECK(a.state_hash() == b.state_hash());
  CHECK(a.state_hash() == d.state_hash());
  CHECK(a.energy().total_j() == b.energy().total_j());
}

TEST_CASE(
    "an engine granted fewer threads than it asks for (inside a parallel region) gives "
    "the same state hash",
    "[twin][determinism]") {
  Engine a = make_bed(1);
  a.step(100);
  // A caller's own parallel region (say two scenes replayed side by side): nested regions get one
  // thread, so the engine's regions run with 1 of the 3 threads it asks for.
  Engine b = make_bed(3);
  const int levels = omp_get_max_active_levels();
  omp_set_max_active_levels(1);
  int outer_threads = 0, inner_threads = 0;
#pragma omp parallel num_threads(2)
  {
#pragma omp single
    {
      outer_threads = omp_get_num_threads();
#pragma omp parallel num_threads(3)
      {
#pragma omp single
        inner_threads = omp_get_num_threads();
      }
      b.step(100);
    }
  }
  omp_set_max_active_levels(levels);
  REQUIRE(outer_threads == 2);
  REQUIRE(inner_threads == 1);
  CHECK(b.stats().touching_pairs == a.stats().touching_pairs);
  CHECK(a.state_hash() == b.state_hash());
}

TEST_CASE("serialize and deserialize restart bit-identically", "[twin][determinism][restart]") {
  Engine a = make_bed(2, 800);
  a.step(60);
  const auto bytes = a.serialize();
  a.step(60);
  Engine b(bed_def(1));
  b.deserialize(bytes);
  CHECK(b.time_s() == Approx(60 * a.dt_s()).epsilon(1e-12));
  b.step(60);
  CHECK(b.step_count() == a.step_count());
  CHECK(b.state_hash() == a.state_hash());
  CHECK(b.taxel_forces().size() == a.taxel_forces().size());
  CHECK(b.plane_forces_B()[0] == a.plane_forces_B()[0]);
}

TEST_CASE("corrupt or mismatched state bytes are refused with a message", "[twin][restart]") {
  Engine a = make_bed(1, 200);
  a.step(5);
  auto bytes = a.serialize();
  Engine b(bed_def(1));
  auto truncated = bytes;
  truncated.resize(bytes.size() - 10);
  CHECK_THROWS_WITH(b.deserialize(truncated), Catch::Contains("truncated at byte"));
  truncated.resize(bytes.size() / 2);
  CHECK_THROWS_WITH(b.deserialize(truncated), Catch::Contains("twin state:"));
  auto bad = bytes;
  bad[0] = 'X';
  CHECK_THROWS_WITH(b.deserialize(bad), Catch::Contains("magic"));
  EngineDef other = bed_def(1);
  other.materials[0].e_n = 0.5;
  Engine c(other);
  CHECK_THROWS_WITH(c.deserialize(bytes), Catch::Contains("different EngineDef"));
  CHECK(b.grain_count() == 0u);  // a refused state leaves the engine untouched
}
