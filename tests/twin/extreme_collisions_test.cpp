// Collisions at the extremes of the mission's parameters (issue 16): e_n 0.05 and 0.99, a 10:1
// size ratio (small on large and large on small), impacts at 0.05 and 1 m/s, the linear and the
// Hertz-Mindlin laws, sphere on sphere and sphere on wall, over incidence angles from grazing to
// head-on, with and without spin. No collision may gain kinetic energy (translation + spin): every
// law here dissipates (e_n < 1), so the energy after is at most the energy before, to round-off.
// (oblique_impact_test.cpp covers e_n 0.3-1 on equal spheres against impulse theory.)
#include <catch2/catch.hpp>
#include <cmath>
#include <sstream>

#include "aosat/twin/engine.hpp"

using namespace aosat::twin;
using Vec3 = Eigen::Vector3d;

namespace {

constexpr double kR = 0.001;  // m, the small sphere

struct Case {
  bool hertz = false;
  bool wall = false;
  double ratio = 1.0;  // mover radius / target radius (pair); 10 or 0.1 for the 10:1 pairs
  double e_n = 0.05;
  double speed = 0.05;
  double angle_deg = 45;  // incidence from the surface (90 = head-on)
  double spin_rad_s = 0.0;
};

std::string describe(const Case& c) {
  std::ostringstream os;
  os << (c.wall ? "wall" : "pair") << (c.hertz ? " Hertz-Mindlin" : " linear") << ", radius ratio "
     << c.ratio << ", e_n " << c.e_n << ", " << c.speed << " m/s at " << c.angle_deg
     << " deg, spin " << c.spin_rad_s << " rad/s";
  return os.str();
}

struct Result {
  double gain = 0.0;  // kinetic energy after / before - 1
  bool finite = true, separated = false;
};

Result collide(const Case& c) {
  const double r_mover = c.wall ? kR : (c.ratio >= 1.0 ? kR * c.ratio : kR);
  const double r_target = c.wall ? 0.0 : (c.ratio >= 1.0 ? kR : kR / c.ratio);
  EngineDef def;
  def.materials[0].e_n = c.e_n;
  def.materials[0].e_t = 0.5;
  def.materials[0].mu_s = 0.5;
  def.materials[0].mu_r = 0.1;
  def.threads = 1;
  def.min_radius_m = kR;
  def.max_radius_m = std::max(r_mover, r_target);
  if (c.hertz) {
    def.contact.law = NormalLaw::hertz;
    def.materials[0].youngs_modulus_pa = 1e8;
    def.contact.hertz_reference_speed_m_s = c.speed;
  } else {
    def.contact.k_n_n_per_m = 1e4;
  }
  if (c.wall) def.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 1}, 0});
  Engine e(def);
  const double a = c.angle_deg * M_PI / 180.0;
  const Vec3 v(c.speed * std::cos(a), 0.0, -c.speed * std::sin(a));
  const double gap = 3.0 * c.speed * e.dt_s();
  const double z0 = c.wall ? r_mover + gap : r_mover + r_target + gap;
  // A grazing sphere meets the target where the incidence line reaches it: start it upstream.
  const double upstream = c.wall ? 0.0 : 0.5 * (r_mover + r_target) * std::cos(a);
  e.add_grain({{-upstream, 0, z0}, v, {0, c.spin_rad_s, 0}, r_mover, 0});
  if (!c.wall) e.add_grain({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, r_target, 0});
  const auto kinetic = [&] {
    const EnergyTerms t = e.energy();
    return t.kinetic_translational_j + t.kinetic_rotational_j;
  };
  const double before = kinetic();  // no contact yet: no spring energy
  Result out;
  const double reach = 4.0 * (r_mover + r_target + upstream) / std::max(c.speed, 1e-9);
  const auto max_steps = std::uint64_t(reach / e.dt_s()) + 2000;
  for (std::uint64_t k = 0; k < max_steps; ++k) {
    e.step();
    const auto& x = e.positions_B();
    if (c.wall) {
      if (x[0].z() > r_mover + gap && e.velocities_B()[0].z() > 0) out.separated = true;
    } else {
      const Vec3 d = x[0] - x[1];
      if (d.norm() > r_mover + r_target + gap &&
          (e.velocities_B()[0] - e.velocities_B()[1]).dot(d) > 0)
        out.separated = true;
    }
    // Two more steps: the dashpot share of a contact reaches half a step past its end.
    if (out.separated) {
      e.step(2);
      break;
    }
  }
  // Kinetic energy plus what the springs still hold: a grazing sphere at e_n 0.05 may still be
  // rolling on the surface at the end (then the springs are not empty).
  const EnergyTerms t = e.energy();
  for (std::size_t i = 0; i < e.grain_count(); ++i)
    out.finite = out.finite && e.positions_B()[i].allFinite() && e.velocities_B()[i].allFinite() &&
                 e.angular_velocities_B()[i].allFinite();
  out.gain = (kinetic() + t.spring_normal_j + t.spring_tangential_j) / before - 1.0;
  return out;
}

}  // namespace

TEST_CASE("no collision gains energy at e_n 0.05 and 0.99, 10:1 sizes, 1 m/s, any angle",
          "[twin][stability][collision]") {
  const double angles[] = {0.5, 3, 10, 20, 30, 45, 60, 75, 89, 90};
  constexpr double kRoundOff = 1e-12;
  int n = 0;
  double worst = -1.0;
  std::string worst_case;
  for (const bool hertz : {false, true})
    for (const bool wall : {false, true})
      for (const double ratio :
           wall ? std::vector<double>{1.0} : std::vector<double>{1.0, 10.0, 0.1})
        for (const double e_n : {0.05, 0.99})
          for (const double speed : {0.05, 1.0})
            for (const double spin : {0.0, 300.0})
              for (const double angle : angles) {
                Case c{hertz, wall, ratio, e_n, speed, angle, spin};
                const Result r = collide(c);
                ++n;
                INFO(describe(c) << ": gain " << r.gain);
                REQUIRE(r.finite);
                // Apart at the end, but a grazing sphere with almost no rebound (0.5 deg at
                // e_n 0.05 leaves the wall at 4e-4 m/s): it may still be rolling on it.
                if (!(angle < 1.0 && e_n < 0.1)) CHECK(r.separated);
                if (r.gain > worst) {
                  worst = r.gain;
                  worst_case = describe(c);
                }
              }
  WARN(n << " collisions; largest relative change of kinetic energy " << worst << " (" << worst_case
         << ")");
  CHECK(worst <= kRoundOff);
}
