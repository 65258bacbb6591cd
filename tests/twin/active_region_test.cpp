// Active region (fidelity knob, docs/twin_fidelity.md): grains outside the box are frozen (fixed
// obstacles that still push back) or removed (out of contacts and integration), and the grains
// inside move as before. A grain falls past a grain outside the region, off-centre by 1.5 mm:
// frozen, it is deflected and the obstacle stays exactly put; removed, it falls through.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/twin/engine.hpp"

using namespace aosat::twin;

namespace {

constexpr double kRadius = 0.002;

EngineDef scene(OutsideRegion outside) {
  EngineDef def;
  def.materials[0].e_n = 0.1;  // lands and stays: no bouncing about the floor
  def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0, 0, -5.0);
  PlaneWallDef floor;
  floor.name = "floor";
  floor.point_B = Eigen::Vector3d::Zero();
  floor.normal_B = Eigen::Vector3d::UnitZ();
  def.planes.push_back(floor);
  def.active_region.enabled = true;
  def.active_region.min_B = Eigen::Vector3d(-1.0, -1.0, -1.0);
  def.active_region.max_B = Eigen::Vector3d(0.001, 1.0, 1.0);  // x <= 1 mm
  def.active_region.outside = outside;
  return def;
}

struct Run {
  double min_distance_m = 1e9;
  bool ever_touching = false;
  Eigen::Vector3d obstacle_start, obstacle_end, obstacle_velocity, faller_end;
  GrainState obstacle_state{}, faller_state{};
};

Run fall_past_obstacle(OutsideRegion outside) {
  Engine e(scene(outside));
  const Eigen::Vector3d obstacle(0.0015, 0.0, 0.010), faller(0.0, 0.0, 0.020);
  e.add_grain({obstacle, {0, 0, 0}, {0, 0, 0}, kRadius, 0});
  e.add_grain({faller, {0, 0, 0}, {0, 0, 0}, kRadius, 0});
  Run run;
  run.obstacle_start = obstacle;
  const auto steps = std::uint64_t(std::ceil(0.3 / e.dt_s()));
  for (std::uint64_t k = 0; k < steps; ++k) {
    e.step(1);
    run.min_distance_m =
        std::min(run.min_distance_m, (e.positions_B()[1] - e.positions_B()[0]).norm());
    run.ever_touching = run.ever_touching || !e.touching_pairs().empty();
  }
  run.obstacle_end = e.positions_B()[0];
  run.obstacle_velocity = e.velocities_B()[0];
  run.faller_end = e.positions_B()[1];
  run.obstacle_state = e.states()[0];
  run.faller_state = e.states()[1];
  return run;
}

}  // namespace

TEST_CASE("a frozen grain outside the active region is a fixed obstacle", "[twin][active]") {
  const Run run = fall_past_obstacle(OutsideRegion::frozen);
  CHECK(run.obstacle_state == GrainState::frozen);
  CHECK(run.faller_state == GrainState::active);
  CHECK(run.obstacle_end == run.obstacle_start);  // exactly: not integrated
  CHECK(run.obstacle_velocity.norm() == 0.0);
  CHECK(run.ever_touching);
  // It pushed back: the faller never sank into it by more than a small overlap ...
  CHECK(run.min_distance_m > 2.0 * kRadius - 1e-4);
  // ... and was deflected to -x, ending on the floor beside it.
  CHECK(run.faller_end.x() < -0.001);
  CHECK(run.faller_end.z() == Approx(kRadius).margin(1e-4));
}

TEST_CASE("a removed grain outside the active region takes no part in contacts", "[twin][active]") {
  const Run run = fall_past_obstacle(OutsideRegion::removed);
  CHECK(run.obstacle_state == GrainState::removed);
  CHECK(run.faller_state == GrainState::active);
  CHECK(run.obstacle_end == run.obstacle_start);
  CHECK_FALSE(run.ever_touching);
  // The faller went straight through where it was, down to the floor.
  CHECK(run.min_distance_m < 0.0016);
  CHECK(run.faller_end.x() == Approx(0.0).margin(1e-12));
  CHECK(run.faller_end.z() == Approx(kRadius).margin(1e-4));
}
