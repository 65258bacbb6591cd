// Oblique impacts, sphere on a wall and sphere on sphere, against rigid-body impulse theory
// (Walton 1993; Foerster et al. 1994): sliding regime dv_t = -mu (dv_n) (the tangential impulse
// is mu times the normal one), spin 5/2 mu dv_n / r; sticking regime with an undamped tangential
// spring of k_t = 2/7 k_n (tangential period = normal period) reverses the contact-point
// velocity: v_t' = 3/7 v_t, spin 10/7 v_t / r. And over the whole grid of the contact model's
// parameters (issue 14: angles 0.5-89.5 deg, e_n, e_t, mu_s, dt factor, linear and
// Hertz-Mindlin, wall and pair) no impact gains kinetic energy and the contact point's tangential
// restitution never exceeds 1.
#include <catch2/catch.hpp>
#include <cmath>
#include <sstream>

#include "aosat/twin/engine.hpp"

using namespace aosat::twin;
using Vec3 = Eigen::Vector3d;

namespace {

constexpr double kR = 0.004;  // m

enum class Law { linear, hertz_mindlin };

struct Setup {
  double e_n = 0.9, e_t = 1.0, mu = 0.1, dt_factor = 50.0;
  Law law = Law::linear;
  bool pair = false;  // sphere on sphere (else on the floor)
};

struct Rebound {
  Vec3 v_in, v_out, w_out;  // the moving sphere's velocity before, velocity and spin after
  Vec3 v_other, w_other;    // the struck sphere after (pair only)
  double kinetic_in_j = 0.0, kinetic_out_j = 0.0;
  double vt_contact_in = 0.0, vt_contact_out = 0.0;  // contact point, along the incident x
  double vn_in = 0.0, vn_out = 0.0;                  // closing speed in, opening speed out
  bool separated = false;
};

EngineDef make_def(const Setup& s, double speed_m_s) {
  EngineDef def;
  def.materials[0].e_n = s.e_n;
  def.materials[0].e_t = s.e_t;
  def.materials[0].mu_s = s.mu;
  def.contact.rolling = false;
  def.contact.twisting = false;
  def.contact.dt_factor = s.dt_factor;
  def.threads = 1;
  def.min_radius_m = def.max_radius_m = kR;  // the time step is known before the grains come
  // Stiff enough that the sphere-sphere normal turns by < 0.1 deg while the contact lasts (the
  // impulse theory takes the normal as fixed).
  if (s.law == Law::linear) {
    def.contact.law = NormalLaw::linear;
    def.contact.k_n_n_per_m = 1e5;
  } else {
    def.contact.law = NormalLaw::hertz;
    def.contact.hertz_tangential = HertzTangential::mindlin;
    def.materials[0].youngs_modulus_pa = 1e9;
    // the time step resolves the contact actually met: the impact speed sets the Hertz t_c
    def.contact.hertz_reference_speed_m_s = speed_m_s;
  }
  if (!s.pair) def.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 1}, 0});
  return def;
}

// The sphere comes in with velocity (vx, 0, -vz): onto the floor z = 0, or onto a resting sphere
// of the same size whose centre is at the origin (the normal at contact is then +Z).
Rebound impact(const Setup& s, double vx, double vz) {
  const double speed = std::hypot(vx, vz);
  Engine e(make_def(s, speed));
  // a few steps of free flight first: the contact starts as it would in a scene
  const double gap = 3.0 * vz * e.dt_s();
  const double z0 = s.pair ? 2.0 * kR + gap : kR + gap;
  e.add_grain({{0, 0, z0}, {vx, 0, -vz}, {0, 0, 0}, kR, 0});
  if (s.pair) e.add_grain({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, kR, 0});
  Rebound out;
  out.v_in = Vec3(vx, 0, -vz);
  out.kinetic_in_j = e.energy().kinetic_translational_j + e.energy().kinetic_rotational_j;
  out.vt_contact_in = vx;
  out.vn_in = vz;
  for (int k = 0; k < 400000; ++k) {
    e.step();
    // apart and moving apart along the line of centres
    const Vec3 d =
        s.pair ? Vec3(e.positions_B()[0] - e.positions_B()[1]) : Vec3(0, 0, e.positions_B()[0].z());
    const Vec3 dv =
        s.pair ? Vec3(e.velocities_B()[0] - e.velocities_B()[1]) : Vec3(e.velocities_B()[0]);
    if (dv.dot(d) > 0 && d.norm() > (s.pair ? 2.0 * kR : kR)) {
      out.separated = true;
      break;
    }
  }
  out.v_out = e.velocities_B()[0];
  out.w_out = e.angular_velocities_B()[0];
  if (s.pair) {
    out.v_other = e.velocities_B()[1];
    out.w_other = e.angular_velocities_B()[1];
  }
  out.kinetic_out_j = e.energy().kinetic_translational_j + e.energy().kinetic_rotational_j;
  // Contact point below the moving sphere's centre: v + w x (-r z) = v_x - r w_y along x; for a
  // pair, relative to the struck sphere's point above its centre: v' + w' x (r z).
  double vt = out.v_out.x() - kR * out.w_out.y();
  if (s.pair) vt -= out.v_other.x() + kR * out.w_other.y();
  out.vt_contact_out = vt;
  out.vn_out = s.pair ? out.v_out.z() - out.v_other.z() : out.v_out.z();
  return out;
}

std::string describe(const Setup& s, double angle_deg) {
  std::ostringstream os;
  os << (s.pair ? "sphere on sphere" : "sphere on wall") << ", "
     << (s.law == Law::linear ? "linear" : "Hertz-Mindlin") << ", incidence " << angle_deg
     << " deg from the surface, e_n " << s.e_n << ", e_t " << s.e_t << ", mu_s " << s.mu
     << ", dt factor " << s.dt_factor;
  return os.str();
}

}  // namespace

TEST_CASE("oblique impact, sliding regime: tangential impulse is mu times the normal impulse",
          "[twin][oblique]") {
  for (const Law law : {Law::linear, Law::hertz_mindlin}) {
    for (const bool pair : {false, true}) {
      // e_n = 0.3 is left out: its dashpot pulls at the end of the contact (tensile normal force,
      // kept as the linear law's restitution formula assumes), where the slider carries no load,
      // so the tangential impulse is mu times the compressive normal impulse only, ~6 % above mu
      // times the net one (measured).
      for (const double e_n : {0.8, 1.0}) {
        for (const double mu : {0.1, 0.3}) {
          Setup s;
          s.law = law;
          s.pair = pair;
          s.e_n = e_n;
          s.e_t = 0.5;
          s.mu = mu;
          const double vz = 0.02;
          // Walton's sliding throughout the contact needs v_t / v_n > 7/2 mu (1 + e_n) (sphere
          // on a wall; more margin for the pair): twice that.
          const double vx = 2.0 * 3.5 * mu * (1.0 + e_n) * vz * (pair ? 2.0 : 1.0) + vz;
          const Rebound rb = impact(s, vx, vz);
          INFO(describe(s, std::atan2(vz, vx) * 180 / M_PI));
          REQUIRE(rb.separated);
          // the normal impulse as it came out (e_n as realised), then the tangential one
          const double dv_n = rb.vn_in + rb.vn_out;  // relative normal velocity change
          if (!pair) {
            CHECK(rb.vn_out / rb.vn_in == Approx(e_n).epsilon(0.02));
            CHECK((vx - rb.v_out.x()) == Approx(mu * dv_n).epsilon(0.02));
            // spin about +Y: the friction force along -X at the contact point below the centre
            CHECK(rb.w_out.y() == Approx(2.5 * mu * dv_n / kR).epsilon(0.02));
          } else {
            // equal masses: each sphere's velocity changes by half the relative change
            CHECK((vx - (rb.v_out.x() - rb.v_other.x())) == Approx(mu * dv_n).epsilon(0.02));
            CHECK(rb.w_out.y() == Approx(2.5 * mu * 0.5 * dv_n / kR).epsilon(0.02));
            CHECK(rb.w_other.y() == Approx(rb.w_out.y()).epsilon(0.02));
          }
        }
      }
    }
  }
}

TEST_CASE("oblique impact, sticking regime: contact-point velocity reversed", "[twin][oblique]") {
  // Undamped tangential spring at 2/7 k_n and a nearly elastic normal: Walton's beta_0 = 1.
  for (const double e_n : {0.99, 1.0}) {
    for (double ratio : {0.05, 0.2}) {
      Setup s;
      s.e_n = e_n;
      s.e_t = 1.0;
      s.mu = 10.0;
      const double vz = 0.02, vx = ratio * vz;
      const Rebound rb = impact(s, vx, vz);
      INFO("vx/vz = " << ratio << " e_n " << e_n);
      CHECK(rb.v_out.x() == Approx(3.0 / 7.0 * vx).epsilon(0.02));
      CHECK(rb.w_out.y() == Approx(10.0 / 7.0 * vx / kR).epsilon(0.02));
      CHECK(-rb.vt_contact_out / rb.vt_contact_in == Approx(1.0).epsilon(0.02));
    }
  }
}

TEST_CASE("no oblique impact gains energy or reverses the contact point faster than it came",
          "[twin][oblique][energy]") {
  // The grid. Each impact's kinetic energy (translation + spin) after must not exceed the
  // one before: to round-off where the normal law dissipates (e_n < 1), and within the
  // integrator's own elastic error where it does not (e_n = 1: leapfrog conserves a shadow energy,
  // so the elastic impact comes out within ~(dt/t_c)^2 of its energy, either side). And the
  // contact point's tangential restitution -v_t'/v_t must stay <= 1: exactly where anything
  // dissipates, within the same elastic error where nothing does (e_n = e_t = 1: measured
  // 1.0013 at dt = t_c/50, either side of 1 as the energy).
  const double angles_deg[] = {0.5, 2, 5, 10, 14, 17, 20, 25, 30, 35, 45, 60, 75, 85, 89.5};
  constexpr double kRoundOff = 1e-12, kElastic = 1e-5, kElasticBeta = 2e-3;
  int impacts = 0;
  double worst_gain_dissipative = -1.0, worst_gain_elastic = -1.0, worst_beta = -2.0;
  double worst_beta_elastic = -2.0;
  std::string dissipative_case, elastic_case, beta_case, beta_elastic_case;
  for (const bool pair : {false, true}) {
    for (const Law law : {Law::linear, Law::hertz_mindlin}) {
      for (const double dt_factor : {50.0, 400.0}) {
        for (const double e_n : {0.3, 0.8, 1.0}) {
          for (const double e_t : {0.2, 0.5, 0.8, 1.0}) {
            for (const double mu : {0.1, 0.3, 1.0}) {
              for (const double angle : angles_deg) {
                Setup s{e_n, e_t, mu, dt_factor, law, pair};
                const double a = angle * M_PI / 180.0, speed = 0.05;
                const Rebound rb = impact(s, speed * std::cos(a), speed * std::sin(a));
                ++impacts;
                const double gain = rb.kinetic_out_j / rb.kinetic_in_j - 1.0;
                const double beta = -rb.vt_contact_out / rb.vt_contact_in;
                const bool elastic = e_n == 1.0;
                double& worst = elastic ? worst_gain_elastic : worst_gain_dissipative;
                if (gain > worst) {
                  worst = gain;
                  (elastic ? elastic_case : dissipative_case) = describe(s, angle);
                }
                const bool lossless = elastic && e_t == 1.0;
                double& top = lossless ? worst_beta_elastic : worst_beta;
                if (beta > top) {
                  top = beta;
                  (lossless ? beta_elastic_case : beta_case) = describe(s, angle);
                }
                const double allowed = elastic ? kElastic : kRoundOff;
                const double beta_allowed = lossless ? 1.0 + kElasticBeta : 1.0;
                if (!rb.separated || gain > allowed || beta > beta_allowed) {
                  INFO(describe(s, angle) << ": energy gain " << gain << ", beta " << beta);
                  CHECK(rb.separated);
                  CHECK(gain <= allowed);
                  CHECK(beta <= beta_allowed);
                }
              }
            }
          }
        }
      }
    }
  }
  CHECK(impacts == 2 * 2 * 2 * 3 * 4 * 3 * 15);
  CHECK(worst_gain_dissipative <= kRoundOff);
  CHECK(worst_gain_elastic <= kElastic);
  CHECK(worst_beta <= 1.0);
  CHECK(worst_beta_elastic <= 1.0 + kElasticBeta);
  WARN("oblique grid: " << impacts
                        << " impacts; largest energy change, e_n < 1: " << worst_gain_dissipative
                        << " (" << dissipative_case << "); e_n = 1: " << worst_gain_elastic << " ("
                        << elastic_case << "); highest tangential restitution " << worst_beta
                        << " (" << beta_case << "), with nothing dissipating " << worst_beta_elastic
                        << " (" << beta_elastic_case << ")");
}
