// The Hertz-Mindlin contact law (docs/twin_physics.md "Normal, Hertz" and "Tangential"):
//  - the normal impact lasts t_c = 3.218 (m / K)^(2/5) v^(-1/5) (Johnson 1985 eq. 11.24 in our
//    time scale): exponent -1/5 in the impact speed, and that prefactor;
//  - the restitution equals the e_n the Tsuji-form damping was inverted for, at any speed;
//  - the tangential force for a small tangential displacement xi at fixed overlap is Mindlin's
//    closed form: F_t = mu F_n (1 - (1 - 16 G* a xi / (3 mu F_n))^(3/2)), whose small-xi limit
//    8 G* a xi is the law's stiffness; and the history follows the contact radius on unloading.
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "aosat/twin/contact_kernels.hpp"
#include "aosat/twin/engine.hpp"
#include "contact_eval.hpp"

using namespace aosat::twin;
using Vec3 = Eigen::Vector3d;

namespace {

constexpr double kR = 0.003;  // m
constexpr double kE = 1e7;    // Pa
constexpr double kNu = 0.25;
constexpr double kRho = 3000.0;  // kg/m^3

struct HeadOn {
  double contact_time_s = 0.0;
  double restitution = 0.0;
};

// A sphere dropped head-on onto the floor at speed v: contact time from the interpolated
// crossings of the touching height, restitution from the rebound speed.
HeadOn head_on(double v, double e_n, double reference_speed) {
  EngineDef def;
  def.materials[0].e_n = e_n;
  def.materials[0].density_kg_m3 = kRho;
  def.materials[0].youngs_modulus_pa = kE;
  def.materials[0].poisson_ratio = kNu;
  def.contact.law = NormalLaw::hertz;
  def.contact.rolling = def.contact.twisting = false;
  def.contact.hertz_reference_speed_m_s = reference_speed;
  def.contact.dt_factor = 400.0;
  def.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 1}, 0});
  def.min_radius_m = def.max_radius_m = kR;  // the time step before the grain is added
  Engine e(def);
  const double z0 = kR + 0.5 * v * e.dt_s();
  e.add_grain({{0, 0, z0}, {0, 0, -v}, {0, 0, 0}, kR, 0});
  double t_in = -1.0, t_out = -1.0, z_prev = z0, t_prev = 0.0;
  for (int k = 0; k < 2000000 && t_out < 0.0; ++k) {
    e.step();
    const double z = e.positions_B()[0].z(), t = e.time_s();
    if (t_in < 0.0 && z < kR) t_in = t_prev + (kR - z_prev) / (z - z_prev) * (t - t_prev);
    if (t_in >= 0.0 && z > kR) t_out = t_prev + (kR - z_prev) / (z - z_prev) * (t - t_prev);
    z_prev = z;
    t_prev = t;
  }
  HeadOn h;
  h.contact_time_s = t_out - t_in;
  h.restitution = e.velocities_B()[0].z() / v;
  return h;
}

}  // namespace

TEST_CASE("Hertz impact: contact time goes as v^-1/5 with Johnson's prefactor",
          "[twin][hertz_mindlin]") {
  const double speeds[] = {0.003, 0.01, 0.03, 0.1, 0.3};
  const double m = kRho * 4.0 / 3.0 * M_PI * kR * kR * kR;
  // wall of the same material: 1/E* = 2 (1 - nu^2) / E
  const double e_star = kernels::hertz_effective_modulus_pa(kE, kNu, kE, kNu);
  const double k_h = kernels::hertz_stiffness(e_star, kR);
  std::vector<double> lx, ly;
  for (double v : speeds) {
    const HeadOn h = head_on(v, 1.0, 0.3);
    const double johnson = 3.2180 * std::pow(m / k_h, 0.4) * std::pow(v, -0.2);
    INFO("v " << v << " m/s: t_c " << h.contact_time_s << " s, closed form " << johnson);
    CHECK(h.contact_time_s == Approx(johnson).epsilon(0.01));
    CHECK(h.restitution == Approx(1.0).epsilon(1e-3));
    lx.push_back(std::log(v));
    ly.push_back(std::log(h.contact_time_s));
  }
  // least-squares slope of log t_c against log v
  const double n = double(lx.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < lx.size(); ++i) {
    sx += lx[i];
    sy += ly[i];
    sxx += lx[i] * lx[i];
    sxy += lx[i] * ly[i];
  }
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  INFO("exponent " << slope);
  CHECK(slope == Approx(-0.2).epsilon(0.01));
}

TEST_CASE("Hertz impact: restitution is the e_n the damping was set for, at any speed",
          "[twin][hertz_mindlin]") {
  for (double e_n : {0.3, 0.5, 0.8, 0.95}) {
    for (double v : {0.01, 0.1}) {
      const HeadOn h = head_on(v, e_n, v);
      INFO("e_n " << e_n << " at " << v << " m/s: measured " << h.restitution);
      CHECK(h.restitution == Approx(e_n).epsilon(0.01));
    }
  }
}

TEST_CASE("Mindlin: tangential force for a small displacement at fixed overlap",
          "[twin][hertz_mindlin]") {
  PairRuntime pr;
  pr.p.e_star_pa = kernels::hertz_effective_modulus_pa(kE, kNu, kE, kNu);
  pr.p.g_star_pa = kernels::mindlin_effective_shear_modulus_pa(kE, kNu, kE, kNu);
  pr.p.mu_s = 0.5;
  pr.p.hertz_alpha = 0.0;  // elastic: no dashpot, the spring alone
  pr.mindlin_alpha_t = 0.0;
  const detail::ContactFlags fl{true, true, false, false, false, true};
  // G = E / 2.5 = 4e6 Pa; 1/G* = 2 (2 - nu) / G
  CHECK(pr.p.g_star_pa == Approx(4e6 / 3.5).epsilon(1e-12));
  const double r_star = 0.5 * kR, overlap = 2e-6, dt = 1e-6, v_t = 1e-4;
  const double a = std::sqrt(r_star * overlap);
  const double f_n = kernels::hertz_stiffness(pr.p.e_star_pa, r_star) * std::pow(overlap, 1.5);
  detail::ContactInput in;
  in.n = Vec3::UnitZ();
  in.overlap = overlap;
  in.v_rel = Vec3(v_t, 0, 0);
  in.w_rel = Vec3::Zero();
  in.m_red = 1e-4;
  in.r_star = r_star;
  in.lever_i = in.lever_j = kR;
  Vec3 s = Vec3::Zero(), th_r = Vec3::Zero();
  double th_t = 0.0;
  for (int step = 1; step <= 200; ++step) {
    const detail::ContactOutput out = detail::evaluate_contact(pr, fl, in, dt, s, th_r, th_t);
    // the displacement at the force time: the first step's increment counts half
    // (contact_kernels.hpp, spring_lead_corrected_damping)
    const double xi = (step - 0.5) * v_t * dt;
    const double f_t = -out.force_i.x();
    const double linear = 8.0 * pr.p.g_star_pa * a * xi;
    const double mindlin =
        pr.p.mu_s * f_n *
        (1.0 - std::pow(1.0 - 16.0 * pr.p.g_star_pa * a * xi / (3.0 * pr.p.mu_s * f_n), 1.5));
    INFO("xi " << xi << " m: F_t " << f_t << " N, 8 G* a xi " << linear << ", Mindlin " << mindlin
               << ", mu F_n " << pr.p.mu_s * f_n);
    CHECK(f_t == Approx(linear).epsilon(1e-12));
    if (linear < 0.02 * pr.p.mu_s * f_n) CHECK(f_t == Approx(mindlin).epsilon(0.01));
  }
  // Unloading at a fixed tangential position: the spring force falls with the contact radius,
  // so its energy f^2 / 2 k_t = f^2 / (16 G* a) falls too (instead of rising as k_t drops).
  const double f_before = -s.x();
  in.v_rel = Vec3(0, 0, -0.005 * overlap / dt);  // separating: closing speed v_rel . n < 0
  const double overlap_before = overlap;
  in.overlap = overlap_before + in.v_rel.z() * dt;  // one step of opening
  detail::evaluate_contact(pr, fl, in, dt, s, th_r, th_t);
  const double f_after = -s.x();
  INFO("f before " << f_before << " after " << f_after);
  CHECK(f_after / f_before == Approx(std::sqrt(in.overlap / overlap_before)).epsilon(1e-9));
  const double energy_before = f_before * f_before / (16.0 * pr.p.g_star_pa * a);
  const double energy_after =
      f_after * f_after / (16.0 * pr.p.g_star_pa * std::sqrt(r_star * in.overlap));
  CHECK(energy_after < energy_before);
}
