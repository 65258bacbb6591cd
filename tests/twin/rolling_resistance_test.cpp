// Rolling and twisting resistance against the closed form of the model (docs/twin_physics.md,
// "Rolling and twisting"): once the slider is reached the resisting torque is constant,
// |M_R| = mu_R a F_n and |M_T| = mu_T a F_n with a = beta R* (R* = r against a wall). Then
//  - a sphere rolling without slip on the floor under a uniform field g decelerates at
//    mu_R a m g / (m r + I / r) = mu_R beta g / 1.4 (I = 2/5 m r^2);
//  - a sphere spinning about the floor normal loses spin at mu_T a m g / I = 2.5 mu_T beta g / r.
// Without rolling/twisting resistance the same grains keep their motion.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/twin/engine.hpp"

using namespace aosat::twin;

namespace {

constexpr double kG = 1.0;         // m/s^2
constexpr double kRadius = 0.002;  // m
constexpr double kBeta = 0.5;

EngineDef floor_scene(double mu_r, double mu_t) {
  EngineDef def;
  def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0, 0, -kG);
  def.materials[0].mu_s = 1.0;  // sticks: the rolling case needs no slip
  def.materials[0].mu_r = mu_r;
  def.materials[0].mu_t = mu_t;
  def.materials[0].beta = kBeta;
  def.materials[0].e_n = 0.5;
  PlaneWallDef floor;
  floor.name = "floor";
  floor.normal_B = Eigen::Vector3d::UnitZ();
  def.planes.push_back(floor);
  return def;
}

// A grain resting on the floor (at its static overlap) with velocity v and spin w.
Engine grain_on_floor(const EngineDef& def, const Eigen::Vector3d& v, const Eigen::Vector3d& w) {
  Engine e(def);
  const double m = def.materials[0].density_kg_m3 * 4.0 / 3.0 * M_PI * std::pow(kRadius, 3);
  const double overlap = m * kG / def.contact.k_n_n_per_m;
  e.add_grain({{0, 0, kRadius - overlap}, v, w, kRadius, 0});
  return e;
}

// Runs until t_s; returns the grain's state then.
void run_until(Engine& e, double t_s) {
  e.step(std::uint64_t(std::llround(t_s / e.dt_s())));
}

}  // namespace

TEST_CASE("a rolling sphere decelerates at mu_R beta g / 1.4", "[twin][rolling]") {
  const double v0 = 0.01, mu_r = 0.1;
  Engine e = grain_on_floor(floor_scene(mu_r, 0.0), {v0, 0, 0}, {0, v0 / kRadius, 0});
  const double t = 0.1;
  run_until(e, t);
  const double decel = (v0 - e.velocities_B()[0].x()) / e.time_s();
  const double want = mu_r * kBeta * kG / 1.4;
  INFO("deceleration " << decel << " m/s^2, closed form " << want);
  CHECK(decel == Approx(want).epsilon(1e-3));
  // Still rolling without slip: contact-point speed far below the grain's speed.
  const double slip = e.velocities_B()[0].x() - kRadius * e.angular_velocities_B()[0].y();
  CHECK(std::abs(slip) < 1e-3 * e.velocities_B()[0].x());

  Engine free = grain_on_floor(floor_scene(0.0, 0.0), {v0, 0, 0}, {0, v0 / kRadius, 0});
  run_until(free, t);
  CHECK(free.velocities_B()[0].x() == Approx(v0).epsilon(1e-3));
}

TEST_CASE("a sphere spinning about the floor normal loses spin at 2.5 mu_T beta g / r",
          "[twin][rolling]") {
  const double w0 = 10.0, mu_t = 0.1;
  Engine e = grain_on_floor(floor_scene(0.0, mu_t), {0, 0, 0}, {0, 0, w0});
  const double t = 0.08;
  run_until(e, t);
  const double spin_down = (w0 - e.angular_velocities_B()[0].z()) / e.time_s();
  const double want = 2.5 * mu_t * kBeta * kG / kRadius;
  INFO("spin-down " << spin_down << " rad/s^2, closed form " << want);
  CHECK(spin_down == Approx(want).epsilon(1e-3));
  CHECK(e.positions_B()[0].head<2>().norm() < 1e-9);  // it spins in place

  Engine free = grain_on_floor(floor_scene(0.0, 0.0), {0, 0, 0}, {0, 0, w0});
  run_until(free, t);
  CHECK(free.angular_velocities_B()[0].z() == Approx(w0).epsilon(1e-3));
}

TEST_CASE("rolling and twisting at their limits: no energy gain in a sphere rolled or spun",
          "[twin][rolling][energy]") {
  // The sliders' springs are reset so that spring and dashpot together carry the limit
  // (docs/twin_physics.md): the total energy (kinetic, potential in the field, contact springs)
  // of a sphere rolled, slid or spun against the floor must never rise above where it started,
  // step after step, for damped and undamped springs and for limits reached at once or late.
  struct Case {
    const char* what;
    Eigen::Vector3d v, w;
    double mu_r, mu_t, e_n, e_t;
  };
  const Case cases[] = {
      {"rolling, e_n 0.5", {0.01, 0, 0}, {0, 0.01 / kRadius, 0}, 0.1, 0.0, 0.5, 0.8},
      {"rolling, e_n 0.95", {0.01, 0, 0}, {0, 0.01 / kRadius, 0}, 0.3, 0.0, 0.95, 0.5},
      {"rolling against the spin (slides first)", {0.01, 0, 0}, {0, -2.0, 0}, 0.1, 0.0, 0.8, 0.8},
      {"spun about the normal", {0, 0, 0}, {0, 0, 20.0}, 0.0, 0.1, 0.5, 0.8},
      {"spun about the normal, e_t 0.2", {0, 0, 0}, {0, 0, 50.0}, 0.0, 0.3, 0.9, 0.2},
      {"rolling and spinning", {0.005, 0.003, 0}, {-1.0, 2.5, 30.0}, 0.2, 0.2, 0.8, 0.8},
  };
  for (const auto& c : cases) {
    EngineDef def = floor_scene(c.mu_r, c.mu_t);
    def.materials[0].e_n = c.e_n;
    def.materials[0].e_t = c.e_t;
    Engine e = grain_on_floor(def, c.v, c.w);
    const double e0 = e.energy().total_j();
    const double kinetic0 = e.energy().kinetic_translational_j + e.energy().kinetic_rotational_j;
    double highest = e0;
    const int steps = int(std::llround(0.2 / e.dt_s()));
    for (int k = 0; k < steps; ++k) {
      e.step();
      highest = std::max(highest, e.energy().total_j());
    }
    const auto end = e.energy();
    INFO(c.what << ": start " << e0 << " J, highest " << highest << " J, end " << end.total_j());
    // The leapfrog's energy wobbles by up to the static normal spring's energy (m g)^2 / 2 k_n
    // (5e-12 J here; measured 4e-12 J at the start, the normal spring settling); a slider that
    // stored energy the motion did not put there gained 5e-8 J here (e_t 0.2, spun about the
    // normal: 12 % of the motion's energy).
    const double m = def.materials[0].density_kg_m3 * 4.0 / 3.0 * M_PI * std::pow(kRadius, 3);
    const double wobble = (m * kG) * (m * kG) / (2.0 * def.contact.k_n_n_per_m);
    CHECK(highest - e0 <= wobble);
    CHECK(end.kinetic_translational_j + end.kinetic_rotational_j < kinetic0);
  }
}
