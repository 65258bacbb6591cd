// Sleeping grains (EngineDef::sleep, docs/twin_physics.md "Sleeping grains"): on a settled bed
// pushed at one corner by the plate, far fewer grains are integrated and the plate's force curve
// stays within the seed-to-seed scatter of runs without sleeping; waking is exact (state hash and
// energy unchanged, no energy gained afterwards); a resting grain hit by a falling one wakes and
// moves; in the spinning chamber a resting grain sleeps through a constant spin and wakes on a spin
// change; and sleeping keeps results bit-identical across thread counts and restarts.
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <numbers>
#include <random>
#include <vector>

#include "aosat/twin/engine.hpp"
#include "polydisperse_support.hpp"

using namespace aosat::twin;

namespace {

constexpr double kBox_m = 0.030;     // square floor side
constexpr double kG_m_s2 = 9.81;     // a ground test: uniform field along -z
constexpr double kSettle_s = 0.40;   // 294 of the 300 grains asleep by then (seed 1)
constexpr double kPushEnd_s = 0.55;  // 1.5 mm at 1 cm/s

// Thresholds for this bed (field g): asleep below 2 % of g, the speed threshold derived from it
// (SleepDef::speed_m_s = 0: 0.2 m/s^2 t_c / pi = 1.6e-5 m/s); woken by a contact beginning or
// ending, or by an imbalance above 2 g, which a grain holds without moving at the cost of an
// elastic displacement m a / k_n = 2.5e-7 m (0.02 % of its radius).
SleepDef bed_sleep() {
  SleepDef s;
  s.enabled = true;
  s.acceleration_m_s2 = 0.2;
  s.wake_acceleration_m_s2 = 2.0 * kG_m_s2;
  s.field_change_m_s2 = 0.2;
  s.after_s = 0.01;
  return s;
}

EngineDef box_def(bool sleep) {
  EngineDef def;
  def.materials[0].e_n = 0.1;  // settles within kSettle_s
  def.materials[0].mu_s = 0.5;
  def.contact.dt_factor = 20.0;
  def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0, 0, -kG_m_s2);
  auto plane = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    PlaneWallDef w;
    w.point_B = p;
    w.normal_B = n;
    def.planes.push_back(w);
  };
  plane({0, 0, 0}, {0, 0, 1});
  plane({0, 0, 0}, {1, 0, 0});
  plane({kBox_m, 0, 0}, {-1, 0, 0});
  plane({0, 0, 0}, {0, 1, 0});
  plane({0, kBox_m, 0}, {0, -1, 0});
  // The plate over one corner: above the grains as they fall, lowered to just above the settled
  // bed (its top at 7.5 mm) once they are down, then pushed 1.5 mm down at 1 cm/s (quasi-static:
  // 0.07 sqrt(g d)), 1 mm into the top layer.
  def.plate.enabled = true;
  def.plate.home_centre_B = Eigen::Vector3d(0.005, 0.005, 0.012);
  def.plate.direction_B = Eigen::Vector3d(0, 0, -1);
  def.plate.radius_m = 0.0045;
  def.plate.t_s = {0.0, 0.15, 0.35, kSettle_s, kPushEnd_s};
  def.plate.extension_m = {0.0, 0.0, 0.004, 0.004, 0.0055};
  if (sleep) def.sleep = bed_sleep();
  return def;
}

// 10 x 10 x 3 grains of radius 1.0-1.4 mm on a jittered lattice, dropped into the box.
std::vector<GrainDef> bed_grains(unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<GrainDef> out;
  for (int layer = 0; layer < 3; ++layer)
    for (int a = 0; a < 10; ++a)
      for (int b = 0; b < 10; ++b) {
        GrainDef g;
        g.radius_m = 0.0010 + 0.0004 * u(rng);
        g.position_B =
            Eigen::Vector3d(0.0015 + 0.003 * a + 0.0002 * (u(rng) - 0.5),
                            0.0015 + 0.003 * b + 0.0002 * (u(rng) - 0.5), 0.0016 + 0.0032 * layer);
        out.push_back(g);
      }
  return out;
}

struct PushRun {
  std::vector<double> force_n;         // plate force, mean over each window of the push
  std::uint64_t integrated_push = 0;   // grain-steps integrated during the push
  std::uint64_t grain_steps_push = 0;  // grains x steps of the push
  std::size_t sleeping_at_push = 0;    // asleep when the plate starts to move
  std::uint64_t wakes = 0;
  double push_wall_s = 0.0;  // wall time of the push (reported, not checked: a shared machine)
};

PushRun push_corner(unsigned seed, bool sleep) {
  Engine e(box_def(sleep));
  e.add_grains(bed_grains(seed));
  const double dt = e.dt_s();
  e.step(std::uint64_t(std::llround(kSettle_s / dt)));
  PushRun run;
  run.sleeping_at_push = e.stats().sleeping_grains;
  const std::uint64_t before = e.stats().integrated_grain_steps;
  const auto push_steps = std::uint64_t(std::llround((kPushEnd_s - kSettle_s) / dt));
  const auto t0 = std::chrono::steady_clock::now();
  constexpr int kWindows = 10;
  const std::uint64_t per_window = push_steps / kWindows;
  for (int wdw = 0; wdw < kWindows; ++wdw) {
    double sum = 0.0;
    for (std::uint64_t k = 0; k < per_window; ++k) {
      e.step();
      sum += e.plate_resisting_force_n();
    }
    run.force_n.push_back(sum / double(per_window));
  }
  run.push_wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  run.integrated_push = e.stats().integrated_grain_steps - before;
  run.grain_steps_push = std::uint64_t(kWindows) * per_window * e.grain_count();
  run.wakes = e.stats().wake_events;
  return run;
}

double rms_difference(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k) s += (a[k] - b[k]) * (a[k] - b[k]);
  return std::sqrt(s / double(a.size()));
}

}  // namespace

TEST_CASE("a plate pushing one corner of a settled bed: 5x fewer grain-steps, same force curve",
          "[twin][sleep]") {
  // 6 runs of 44,000 steps: minutes under the sanitizers (the other cases here run there).
  if (std::getenv("AOSAT_UNDER_SANITIZER")) {
    WARN("skipped under the sanitizers (AOSAT_UNDER_SANITIZER)");
    return;
  }
  const std::vector<unsigned> seeds{1, 2, 3};
  std::vector<PushRun> awake, asleep;
  for (unsigned s : seeds) {
    awake.push_back(push_corner(s, false));
    asleep.push_back(push_corner(s, true));
  }
  // Without sleeping every grain is integrated every step.
  for (const PushRun& r : awake) CHECK(r.integrated_push == r.grain_steps_push);
  // Seed-to-seed scatter of the force curve without sleeping: RMS difference of each seed's
  // curve from the mean curve.
  const std::size_t nw = awake[0].force_n.size();
  std::vector<double> mean(nw, 0.0);
  for (const PushRun& r : awake)
    for (std::size_t k = 0; k < nw; ++k) mean[k] += r.force_n[k] / double(seeds.size());
  double scatter = 0.0;
  for (const PushRun& r : awake) scatter += rms_difference(r.force_n, mean) / double(seeds.size());
  INFO("seed scatter (RMS about the mean curve) " << scatter << " N; final mean force "
                                                  << mean.back() << " N");
  for (const PushRun& r : awake) CHECK(r.force_n.back() > 0.0);  // the plate reached the bed
  for (std::size_t s = 0; s < seeds.size(); ++s) {
    const double saving = double(asleep[s].grain_steps_push) /
                          double(std::max<std::uint64_t>(1, asleep[s].integrated_push));
    const double diff = rms_difference(asleep[s].force_n, awake[s].force_n);
    INFO("seed " << seeds[s] << ": " << asleep[s].sleeping_at_push
                 << " grains asleep when the push starts, " << asleep[s].wakes
                 << " wake events, grain-steps saved x" << saving << ", force curve RMS difference "
                 << diff << " N (scatter " << scatter << " N), push wall time "
                 << asleep[s].push_wall_s << " s against " << awake[s].push_wall_s << " s");
    CHECK(saving >= 5.0);
    CHECK(diff <= scatter);
  }
}

TEST_CASE("waking is exact: the frozen state comes back unchanged and gains no energy",
          "[twin][sleep]") {
  EngineDef def = box_def(true);
  def.plate.enabled = false;
  Engine e(def);
  e.add_grains(bed_grains(7));
  e.step(std::uint64_t(std::llround(kSettle_s / e.dt_s())));
  REQUIRE(e.stats().sleeping_grains >= 290u);  // of 300
  const std::uint64_t hash = e.state_hash();
  const EnergyTerms before = e.energy();
  e.wake_all();
  CHECK(e.stats().sleeping_grains == 0u);
  CHECK(e.state_hash() == hash);
  CHECK(e.energy().total_j() == before.total_j());
  CHECK(e.energy().spring_tangential_j == before.spring_tangential_j);
  // From the frozen state the bed only dissipates (no driving, the field is conservative).
  double highest = -1e300;
  for (int k = 0; k < 40; ++k) {
    e.step(50);
    highest = std::max(highest, e.energy().total_j());
  }
  const double scale = std::abs(before.uniform_potential_j);
  INFO("energy before waking " << before.total_j() << " J, highest after " << highest << " J");
  CHECK(highest <= before.total_j() + 1e-9 * scale);
}

TEST_CASE("a resting grain hit by a falling grain wakes and moves", "[twin][sleep]") {
  EngineDef def;
  def.materials[0].e_n = 0.3;
  def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0, 0, -kG_m_s2);
  PlaneWallDef floor;
  def.planes.push_back(floor);
  def.sleep = bed_sleep();
  Engine e(def);
  const double r = 0.001;
  e.add_grain({{0, 0, r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  e.step(std::uint64_t(std::ceil(0.05 / e.dt_s())));
  REQUIRE(e.states()[0] == GrainState::sleeping);
  const Eigen::Vector3d rest = e.positions_B()[0];
  const double energy_rest = e.energy().total_j();
  // Dropped from 5 mm above, 0.6 r off-centre: it strikes the sleeper's shoulder.
  const double t_drop = e.time_s();
  e.schedule_grain(t_drop, {{0.6 * r, 0, 7 * r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  const double energy_start =
      energy_rest + e.masses_kg()[0] * kG_m_s2 * 7 * r;  // the faller's potential
  bool woke = false;
  double highest = -1e300, fastest = 0.0;
  // 0.06 s: it falls 4.1 mm onto the sleeper in 0.029 s.
  for (int k = 0; k < 12000; ++k) {
    e.step();
    woke = woke || e.states()[0] == GrainState::active;
    fastest = std::max(fastest, e.velocities_B()[0].norm());
    if (e.grain_count() == 2) highest = std::max(highest, e.energy().total_j());
  }
  CHECK(woke);
  CHECK(e.stats().wake_events >= 1u);
  const double moved = (e.positions_B()[0] - rest).norm();
  INFO("the struck grain moved " << moved << " m, at up to " << fastest << " m/s");
  CHECK(moved > 0.01 * r);
  CHECK(fastest > 10.0 * def.sleep.speed_m_s);
  CHECK(highest <= energy_start * (1.0 + 1e-6));
}

TEST_CASE("a sleeper's floor contact is held at its force at rest: the floor still carries it",
          "[twin][sleep]") {
  // Two grains resting on the floor, one stacked on the other, asleep: their floor contact is
  // dormant (not evaluated) but the floor force stays the stack's weight, to the imbalance a
  // sleeper may hold (SleepDef::acceleration_m_s2 each), bit-identical from step to step, and a
  // restart holds the same force.
  EngineDef def;
  def.materials[0].e_n = 0.3;
  def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0, 0, -kG_m_s2);
  def.planes.push_back(PlaneWallDef{});
  def.sleep = bed_sleep();
  Engine e(def);
  const double r = 0.001;
  e.add_grain({{0, 0, r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  e.add_grain({{0, 0, 3 * r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  e.step(std::uint64_t(std::ceil(0.1 / e.dt_s())));
  REQUIRE(e.stats().sleeping_grains == 2u);
  const double weight = (e.masses_kg()[0] + e.masses_kg()[1]) * kG_m_s2;
  const Eigen::Vector3d held = e.plane_forces_B()[0];
  INFO("floor force " << -held.z() << " N, weight " << weight << " N");
  CHECK(std::abs(-held.z() - weight) <=
        (e.masses_kg()[0] + e.masses_kg()[1]) * def.sleep.acceleration_m_s2);
  CHECK(e.stats().wall_contacts == 1u);
  const std::vector<std::uint8_t> saved = e.serialize();
  e.step(1000);
  CHECK(e.plane_forces_B()[0] == held);
  CHECK(e.stats().sleeping_grains == 2u);
  Engine back(def);
  back.deserialize(saved);
  back.step(1000);
  CHECK(back.plane_forces_B()[0] == held);
  CHECK(back.state_hash() == e.state_hash());
}

TEST_CASE(
    "in the spinning chamber a resting grain sleeps through a constant spin and wakes on a "
    "spin change",
    "[twin][sleep]") {
  // A grain on the outer floor 0.15 m from the spin axis (x): centrifugal field 0.0148 m/s^2 at
  // 3 RPM, held by the floor's contact. A ramp to 3.5 RPM over 1 s from t = 0.3 s adds an Euler
  // term omega_dot x r = 0.0078 m/s^2, above the wake threshold (2e-3 m/s^2).
  EngineDef def;
  def.materials[0].e_n = 0.3;
  const double r = 0.001, z_floor = -0.15;
  def.spin = SpinStateSeries::ramp_rpm(0.3, 3.0, 1.3, 3.5, Eigen::Vector3d::UnitX());
  PlaneWallDef floor;
  floor.point_B = Eigen::Vector3d(0, 0, z_floor);
  floor.normal_B = Eigen::Vector3d::UnitZ();
  def.planes.push_back(floor);
  def.sleep.enabled = true;  // the defaults: set for this field
  def.sleep.after_s = 0.02;
  Engine e(def);
  // At its equilibrium overlap already (m a / k_n), at rest.
  const double m = 3000.0 * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  const double a_c = std::pow(rpm_to_rad_s(3.0), 2) * (-z_floor - r);
  e.add_grain({{0, 0, z_floor + r - m * a_c / 1000.0}, {0, 0, 0}, {0, 0, 0}, r, 0});
  e.step(std::uint64_t(std::ceil(0.05 / e.dt_s())));
  REQUIRE(e.states()[0] == GrainState::sleeping);
  const Eigen::Vector3d rest = e.positions_B()[0];
  const std::uint64_t wakes_before = e.stats().wake_events;
  e.step(std::uint64_t(std::ceil((0.29 - e.time_s()) / e.dt_s())));
  // Constant spin: still asleep, exactly where it fell asleep.
  CHECK(e.states()[0] == GrainState::sleeping);
  CHECK(e.stats().wake_events == wakes_before);
  CHECK(e.positions_B()[0] == rest);
  bool woke = false;
  while (e.time_s() < 0.31) {
    e.step();
    woke = woke || e.states()[0] == GrainState::active;
  }
  CHECK(woke);
  // The Euler term pushes it along -y (omega_dot x r with r along -z, omega_dot along +x).
  CHECK(e.positions_B()[0].y() < rest.y());
}

TEST_CASE("with sleeping on, 1 and 2 threads and a restart give the same state hash",
          "[twin][sleep][determinism]") {
  // Loose thresholds on a jostling polydisperse bed: grains fall asleep and wake every few steps.
  auto make = [](int threads) {
    EngineDef def;
    def.threads = threads;
    def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0, 0, -kG_m_s2);
    PlaneWallDef floor;
    floor.point_B = Eigen::Vector3d(0, 0, -0.16);
    def.planes.push_back(floor);
    def.sleep.enabled = true;
    def.sleep.speed_m_s = 0.05;
    def.sleep.acceleration_m_s2 = 20.0;
    def.sleep.wake_acceleration_m_s2 = 40.0;
    def.sleep.after_s = 0.0;
    Engine e(def);
    // 2500 grains: above the size where the loops go parallel (kParallelMin = 2048).
    e.add_grains(test::polydisperse(2500, 0.001, {-0.1, -0.1, -0.16}, {0.1, 0.1, -0.11}, 7, 0.02));
    return e;
  };
  Engine a = make(1), b = make(2);
  a.step(100);
  b.step(60);
  const std::vector<std::uint8_t> bytes = b.serialize();
  Engine c = make(2);
  c.deserialize(bytes);
  b.step(40);
  c.step(40);
  INFO("sleep events " << a.stats().sleep_events << ", wake events " << a.stats().wake_events);
  CHECK(a.stats().sleep_events > 100u);
  CHECK(a.stats().wake_events > 10u);
  CHECK(a.state_hash() == b.state_hash());
  CHECK(b.state_hash() == c.state_hash());
  CHECK(a.energy().total_j() == b.energy().total_j());
}
