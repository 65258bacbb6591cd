// Free motion in the spinning chamber against the closed form: the grain moves on a straight line
// in the inertial frame, so in B (rotating at omega about +X)
//   r_B(t) = R_x(-omega t) (r0 + (v0 + omega x r0) t),
// which shows the Coriolis deflection. A grain resting on the floor stays at rest.
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/geometry/geometry.hpp"
#include "aosat/twin/chamber.hpp"
#include "aosat/twin/engine.hpp"

using namespace aosat::twin;

namespace {

Eigen::Vector3d analytic_B(const Eigen::Vector3d& r0, const Eigen::Vector3d& v0,
                           const Eigen::Vector3d& omega, double t) {
  const Eigen::Vector3d v_n = v0 + omega.cross(r0);
  const Eigen::Vector3d r_n = r0 + v_n * t;
  return Eigen::AngleAxisd(-omega.norm() * t, omega.normalized()).toRotationMatrix() * r_n;
}

}  // namespace

TEST_CASE("a free grain follows the rotating-frame trajectory over one spin period",
          "[twin][frame]") {
  for (double rpm : {3.0, 0.1}) {
    EngineDef def;
    def.spin = SpinStateSeries::constant_rpm(rpm, Eigen::Vector3d::UnitX());
    // Soft contacts (no contact happens) keep the step count of a 0.1 RPM period small.
    def.contact.k_n_n_per_m = rpm > 1.0 ? 10.0 : 1.0;
    Engine e(def);
    const Eigen::Vector3d r0(0.02, -0.03, -0.12), v0(0.004, 0.01, -0.002);
    e.add_grain({r0, v0, {0, 0, 0}, 0.01, 0});
    const Eigen::Vector3d omega = e.spin_at(0).omega_BN_B_rad_s;
    const double period = 2.0 * M_PI / omega.norm();
    const auto n = std::uint64_t(std::llround(period / e.dt_s()));
    e.step(n);
    const Eigen::Vector3d want = analytic_B(r0, v0, omega, e.time_s());
    const double rel = (e.positions_B()[0] - want).norm() / want.norm();
    INFO(rpm << " RPM: " << n << " steps, relative position error " << rel);
    CHECK(rel < 1e-6);
    // The deflection is real: a straight line in B would be far off.
    CHECK((r0 + v0 * e.time_s() - want).norm() / want.norm() > 1e-2);
  }
}

TEST_CASE("a grain resting on the floor of the spinning chamber stays at rest", "[twin][frame]") {
  EngineDef def;
  def.spin = SpinStateSeries::constant_rpm(1.0, Eigen::Vector3d::UnitX());
  add_chamber_walls(def, aosat::geometry::nominal_laboratory(), 0);
  Engine e(def);
  const double r = 0.004, z_floor = -0.16;
  const double omega = rpm_to_rad_s(1.0);
  // Centrifugal load m omega^2 |z| balanced by k_n overlap (the floor is farthest from the axis).
  GrainDef g{{0.0, 0.0, z_floor + r}, {0, 0, 0}, {0, 0, 0}, r, 0};
  const double m = def.materials[0].density_kg_m3 * 4.0 / 3.0 * M_PI * r * r * r;
  const double overlap = m * omega * omega * std::abs(z_floor + r) / def.contact.k_n_n_per_m;
  g.position_B.z() -= overlap;
  e.add_grain(g);
  const Eigen::Vector3d start = e.positions_B()[0];
  e.step(50000);
  CHECK((e.positions_B()[0] - start).norm() < 1e-9);
  CHECK(e.velocities_B()[0].norm() < 1e-9);
  CHECK(e.angular_velocities_B()[0].norm() < 1e-9);
  // The floor carries the centrifugal weight of the grain.
  CHECK(-e.plane_forces_B()[floor_z_min].z() ==
        Approx(m * omega * omega * std::abs(start.z())).epsilon(1e-6));
}

TEST_CASE("a free grain in a uniform field follows the parabola; energy with its potential holds",
          "[twin][frame]") {
  EngineDef def;
  def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0.0, 2.0e-3, -1.0e-2);
  def.contact.k_n_n_per_m = 10.0;
  Engine e(def);
  const Eigen::Vector3d r0(0.01, -0.02, 0.03), v0(0.003, -0.001, 0.02);
  e.add_grain({r0, v0, {0, 0, 0}, 0.002, 0});
  const double e0 = e.energy().total_j();
  e.step(20000);
  const double t = e.time_s();
  const Eigen::Vector3d g = def.uniform_acceleration_B_m_s2;
  const Eigen::Vector3d want = r0 + v0 * t + 0.5 * g * t * t;
  // Leapfrog is exact for a constant acceleration: round-off only.
  CHECK((e.positions_B()[0] - want).norm() < 1e-12);
  CHECK((e.velocities_B()[0] - (v0 + g * t)).norm() < 1e-12);
  CHECK(std::abs(e.energy().total_j() - e0) < 1e-12 * std::abs(e.energy().uniform_potential_j));
  CHECK(e.energy().uniform_potential_j != 0.0);
}

TEST_CASE("a non-finite uniform field is refused naming it", "[twin][frame]") {
  EngineDef def;
  def.uniform_acceleration_B_m_s2.x() = std::nan("");
  CHECK_THROWS_WITH(Engine(def), Catch::Contains("uniform_acceleration_B_m_s2"));
}
