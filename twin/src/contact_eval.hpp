// One contact evaluated from the kernels (contact_kernels.hpp), one at a time: the reference for
// the engine's batched law (pair_batch.cpp, grain-grain and grain-wall), which pair_batch_test
// checks against it to round-off (private).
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
  bool mindlin = false;  // Hertz law with Mindlin's tangential stiffness (else constant k_t)
};

// The normal dashpot force jumps at the start and end of a contact (c v_n at zero overlap), which
// a point-evaluated leapfrog resolves only to O(dt) and with a jitter that depends on where in
// the step the contact ends. The dashpot term is therefore averaged over the step interval
// [t - dt/2, t + dt/2] with the overlap taken linear in time (d(t) = d + v_n (t - t_k)): weight
// = fraction of the interval in contact. The Hertz elastic term stays point-evaluated (smooth at
// zero overlap); the linear one is averaged at the first and last step (see below). in.overlap
// may be <= 0 here: a contact that begins or ended within half a step gets its share.
inline __attribute__((always_inline)) ContactOutput evaluate_contact(
    const PairRuntime& pr, const ContactFlags& fl, const ContactInput& in, double dt, Vec3& s,
    Vec3& theta_r, double& theta_t) {
  using namespace kernels;
  const double v_n = in.v_rel.dot(in.n);  // closing speed
  const double half = 0.5 * dt * std::abs(v_n);
  const bool touching = in.overlap > 0.0;
  double weight = 1.0;  // fraction of the step interval in contact
  if (in.overlap < half) weight = (in.overlap + half) / (2.0 * half);
  const double sqrt_m_red = std::sqrt(in.m_red);  // every dashpot below scales with it
  double f_n, c_n, k_n;
  double k_h = 0.0;  // Hertz stiffness K (N/m^1.5)
  if (fl.hertz) {
    // Hertz overlap^(1/4), or its mean over the part of the interval in contact.
    double d_quarter = touching ? std::sqrt(std::sqrt(in.overlap)) : 0.0;
    if (in.overlap < half) d_quarter = std::sqrt(std::sqrt(in.overlap + half)) / 1.25;
    k_h = hertz_stiffness(pr.p.e_star_pa, in.r_star);
    const double el = touching ? k_h * in.overlap * std::sqrt(in.overlap) : 0.0;
    f_n = el + weight * pr.p.hertz_alpha * std::sqrt(in.m_red * k_h) * d_quarter * v_n;
    k_n = pr.k_ref;
    c_n = pr.c_ref_per_sqrt_m * sqrt_m_red;
  } else {
    k_n = pr.p.k_n_n_per_m;
    c_n = pr.c_n_per_sqrt_m * sqrt_m_red;
    // The linear spring has a kink at zero overlap; at the first and last step of a contact it
    // is averaged over the step interval as well (k d_max^2 / (4 half), which joins k overlap
    // continuously at overlap = half). That smooths the kink to first order and cuts the
    // per-collision energy error of an elastic impact by an order of magnitude, keeping the
    // scheme time-reversible (the average depends on |v_n| only).
    const double el =
        in.overlap >= half
            ? k_n * in.overlap
            : (half > 0.0 ? k_n * (in.overlap + half) * (in.overlap + half) / (4.0 * half) : 0.0);
    f_n = el + weight * c_n * v_n;
  }
  double f_total = f_n;
  if (touching && fl.cohesion && pr.cohesive)
    f_total -= cohesion_force_n(pr.p.surface_energy_j_m2, in.r_star);
  ContactOutput out;
  out.force_i = -f_total * in.n;
  out.torque_i.setZero();
  out.torque_j.setZero();
  if (!touching) return out;  // dashpot share only: no friction, no history
  const double load = f_n > 0.0 ? f_n : 0.0;
  if (fl.tangential) {
    const Vec3 v_t = in.v_rel - v_n * in.n;
    double k_t = pr.k_t, c_t = pr.c_t_per_sqrt_m * sqrt_m_red, history_scale = 1.0;
    if (fl.hertz && fl.mindlin) {
      // Mindlin stiffness, Tsuji-form dashpot eta_t = ratio alpha sqrt(m K) overlap^(1/4), and
      // the history scaled down with the contact radius while unloading (contact_kernels.hpp).
      k_t = mindlin_stiffness_n_per_m(pr.p.g_star_pa, in.r_star, in.overlap);
      c_t = pr.mindlin_alpha_t * std::sqrt(in.m_red * k_h) * std::sqrt(std::sqrt(in.overlap));
      history_scale = mindlin_unloading_scale(in.overlap, v_n, dt);
    }
    const Vec3 f_t = tangential_force(s, in.n, v_t, dt, k_t, c_t, pr.p.mu_s, load, history_scale);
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
      const double c_t = pr.c_t_per_sqrt_m * sqrt_m_red;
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
