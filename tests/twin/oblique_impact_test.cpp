// Oblique impact of a sphere on a wall against rigid-body impulse theory (Walton 1993; Foerster
// et al. 1994): sliding regime dv_t = -mu (1 + e_n) v_n, spin 5/2 mu (1 + e_n) v_n / r; sticking
// regime with an undamped tangential spring of k_t = 2/7 k_n (tangential period = normal period)
// reverses the contact-point velocity: v_t' = 3/7 v_t, spin 10/7 v_t / r. And no impact, at any
// incidence, gains energy.
#include <catch2/catch.hpp>
#include <cmath>

#include "aosat/twin/engine.hpp"

using namespace aosat::twin;

namespace {

struct Rebound {
  Eigen::Vector3d v, w;
  double energy_in, energy_out;
};

Rebound impact(double vx, double vz, double mu, double e_n, double e_t) {
  EngineDef def;
  def.materials[0].e_n = e_n;
  def.materials[0].e_t = e_t;
  def.materials[0].mu_s = mu;
  def.contact.rolling = false;
  def.contact.twisting = false;
  def.contact.k_n_n_per_m = 1000.0;
  def.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 1}, 0});
  Engine e(def);
  const double r = 0.004;
  e.add_grain({{0, 0, r + 1e-6}, {vx, 0, -vz}, {0, 0, 0}, r, 0});
  Rebound out;
  out.energy_in = e.energy().total_j();
  for (int k = 0; k < 200000; ++k) {
    e.step();
    if (e.velocities_B()[0].z() > 0 && e.positions_B()[0].z() > r + 1e-6) break;
  }
  out.v = e.velocities_B()[0];
  out.w = e.angular_velocities_B()[0];
  out.energy_out = e.energy().total_j();
  return out;
}

}  // namespace

TEST_CASE("oblique impact, sliding regime: Coulomb impulse and spin", "[twin][oblique]") {
  const double r = 0.004, vz = 0.02, mu = 0.1, e_n = 0.9;
  for (double ratio : {2.0, 5.0, 20.0}) {
    const double vx = ratio * vz;
    const Rebound rb = impact(vx, vz, mu, e_n, 1.0);
    INFO("vx/vz = " << ratio);
    CHECK(rb.v.z() / vz == Approx(e_n).epsilon(0.01));
    CHECK((vx - rb.v.x()) == Approx(mu * (1 + e_n) * vz).epsilon(0.02));
    // Spin about +Y: the friction force along -X at the contact point below the centre.
    CHECK(rb.w.y() == Approx(2.5 * mu * (1 + e_n) * vz / r).epsilon(0.02));
    const double rebound_angle = std::atan2(rb.v.x(), rb.v.z());
    CHECK(rebound_angle == Approx(std::atan2(vx - mu * (1 + e_n) * vz, e_n * vz)).epsilon(0.01));
  }
}

TEST_CASE("oblique impact, sticking regime: contact-point velocity reversed", "[twin][oblique]") {
  const double r = 0.004, vz = 0.02;
  for (double ratio : {0.05, 0.2}) {
    const double vx = ratio * vz;
    const Rebound rb = impact(vx, vz, 10.0, 0.99, 1.0);
    INFO("vx/vz = " << ratio);
    CHECK(rb.v.x() == Approx(3.0 / 7.0 * vx).epsilon(0.03));
    CHECK(rb.w.y() == Approx(10.0 / 7.0 * vx / r).epsilon(0.03));
  }
}

TEST_CASE("no oblique impact gains energy, grazing incidence included", "[twin][oblique][energy]") {
  for (double angle_deg : {0.5, 2.0, 10.0, 30.0, 60.0, 85.0, 89.5}) {
    for (double mu : {0.05, 0.5, 5.0}) {
      for (double e_t : {0.2, 1.0}) {
        const double a = angle_deg * M_PI / 180.0, speed = 0.05;
        const Rebound rb = impact(speed * std::cos(a), speed * std::sin(a), mu, 1.0, e_t);
        INFO("incidence " << angle_deg << " deg from the wall, mu " << mu << " e_t " << e_t);
        CHECK(rb.energy_out <= rb.energy_in * (1.0 + 1e-9));
      }
    }
  }
}
