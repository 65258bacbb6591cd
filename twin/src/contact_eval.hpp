// One contact evaluated from the kernels (contact_kernels.hpp), shared by the grain-grain and
// grain-wall passes of the engine (private).
#pragma once

#include "aosat/twin/contact_kernels.hpp"
#include "engine_impl.hpp"

namespace aosat::twin::detail {

struct ContactInput {
  Vec3 n;          // unit, from i towards j
  double overlap;  // m, > 0
  Vec3 v_rel;      // contact-point velocity of i relative to j
  Vec3 w_rel;      // omega_i - omega_j
  double m_red;    // kg
  double r_star;   // m
  double lever_i;  // m, centre of i to the contact point
  double lever_j;  // m (0 for a wall)
};

struct ContactOutput {
  Vec3 force_i;   // on i
  Vec3 torque_i;  // on i
  Vec3 torque_j;  // on j
};

struct ContactFlags {
  bool hertz, tangential, rolling, twisting, cohesion;
};

inline ContactOutput evaluate_contact(const PairRuntime& pr, const ContactFlags& fl,
                                      const ContactInput& in, double dt, Vec3& s, Vec3& theta_r,
                                      double& theta_t) {
  using namespace kernels;
  const double v_n = in.v_rel.dot(in.n);  // closing speed
  double f_n, c_n, k_n;
  if (fl.hertz) {
    const double k_h = hertz_stiffness(pr.p.e_star_pa, in.r_star);
    f_n = normal_hertz_n(in.overlap, v_n, k_h, in.m_red, pr.p.hertz_alpha);
    k_n = pr.k_ref;
    c_n = pr.damp_ref * std::sqrt(k_n * in.m_red);
  } else {
    k_n = pr.p.k_n_n_per_m;
    c_n = pr.damp_n * std::sqrt(k_n * in.m_red);
    f_n = normal_linear_n(in.overlap, v_n, k_n, c_n);
  }
  double f_total = f_n;
  if (fl.cohesion && pr.cohesive) f_total -= cohesion_force_n(pr.p.surface_energy_j_m2, in.r_star);
  ContactOutput out;
  out.force_i = -f_total * in.n;
  out.torque_i.setZero();
  out.torque_j.setZero();
  const double load = f_n > 0.0 ? f_n : 0.0;
  if (fl.tangential) {
    const Vec3 v_t = in.v_rel - v_n * in.n;
    const double c_t = pr.damp_t * std::sqrt(pr.k_t * in.m_red);
    const Vec3 f_t = tangential_force(s, in.n, v_t, dt, pr.k_t, c_t, pr.p.mu_s, load);
    out.force_i += f_t;
    const Vec3 arm = in.n.cross(f_t);
    out.torque_i += in.lever_i * arm;
    out.torque_j += in.lever_j * arm;
  }
  if (fl.rolling || fl.twisting) {
    const double a = pr.p.beta * in.r_star;  // contact radius
    if (fl.rolling) {
      const double k_r = rolling_stiffness(k_n, a);
      const double c_r = 0.25 * c_n * a * a;
      const Vec3 m_r = rolling_torque(theta_r, in.n, in.w_rel, dt, k_r, c_r, pr.p.mu_r * a * load);
      out.torque_i += m_r;
      out.torque_j -= m_r;
    }
    if (fl.twisting) {
      const double c_t = pr.damp_t * std::sqrt(pr.k_t * in.m_red);
      const double k_tw = twisting_stiffness(pr.k_t, a);
      const double c_tw = 0.5 * c_t * a * a;
      const Vec3 m_t =
          twisting_torque(theta_t, in.n, in.w_rel, dt, k_tw, c_tw, pr.p.mu_t * a * load);
      out.torque_i += m_t;
      out.torque_j -= m_t;
    }
  }
  return out;
}

}  // namespace aosat::twin::detail
