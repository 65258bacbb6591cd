// Contact physics split by effect (normal, damping, tangential, rolling, twisting, cohesion):
// stateless kernels on plain values, shared by the engine and the unit tests so both use one
// formula. Sources per kernel: docs/twin_physics.md.
//
// Conventions for a contact between body i and body j (j may be a wall):
//   n       unit normal from i towards j (for a wall: from the grain towards the wall),
//   overlap r_i + r_j - |x_j - x_i| > 0 (m),
//   v_rel   velocity of i's contact point relative to j's (m/s); closing speed = v_rel . n,
//   forces returned act on i (j gets the opposite), torques are the torque on i.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <numbers>

namespace aosat::twin::kernels {

using Vec3 = Eigen::Vector3d;

// ---- Normal: linear spring-dashpot (Cundall & Strack 1979; Schwartz et al. 2012 eq. 5) ----

// Dashpot coefficient c_n (N s/m) giving restitution e for a linear spring k with reduced mass m,
// for a contact that ends when the overlap returns to zero: from the damped oscillator,
//   e = exp(-pi zeta / sqrt(1 - zeta^2)),  c = 2 zeta sqrt(k m)
//   => c = -2 ln(e) sqrt(k m) / sqrt(pi^2 + ln(e)^2).
inline double linear_damping_n_s_per_m(double k_n_per_m, double m_red_kg, double e) {
  const double l = std::log(e);
  return -2.0 * l * std::sqrt(k_n_per_m * m_red_kg) /
         std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
}

// Contact duration of the linear spring-dashpot: t_c = pi / sqrt(k/m - (c / 2m)^2).
inline double linear_contact_time_s(double k_n_per_m, double m_red_kg, double c_n_s_per_m) {
  const double g = c_n_s_per_m / (2.0 * m_red_kg);
  return std::numbers::pi / std::sqrt(k_n_per_m / m_red_kg - g * g);
}

// Normal force magnitude along -n on i (positive = repulsive), linear law.
inline double normal_linear_n(double overlap_m, double closing_speed_m_s, double k_n, double c_n) {
  return k_n * overlap_m + c_n * closing_speed_m_s;
}

// ---- Normal: Hertz with viscoelastic damping (LAMMPS pair granular hertz + damping tsuji) ----

// Hertz stiffness K (N/m^1.5) with F = K overlap^1.5: K = 4/3 E* sqrt(R*).
inline double hertz_stiffness(double e_star_pa, double r_star_m) {
  return 4.0 / 3.0 * e_star_pa * std::sqrt(r_star_m);
}
// Effective modulus 1/E* = (1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j. A wall of E = inf: pass e_j <= 0.
inline double hertz_effective_modulus_pa(double e_i, double nu_i, double e_j, double nu_j) {
  double inv = (1.0 - nu_i * nu_i) / e_i;
  if (e_j > 0.0) inv += (1.0 - nu_j * nu_j) / e_j;
  return 1.0 / inv;
}
// F_n = K d^1.5 + alpha sqrt(m K) d^0.25 v_closing. With this damping (Tsuji et al. 1992) the
// restitution does not depend on impact speed; alpha(e) is found by solving the dimensionless
// collision y'' = -y^1.5 - alpha y^0.25 y', y(0) = 0, y'(0) = 1 (ends at y = 0), e = -y'(end).
inline double normal_hertz_n(double overlap_m, double closing_speed_m_s, double k_hertz,
                             double m_red_kg, double alpha) {
  const double s = std::sqrt(overlap_m);
  return k_hertz * overlap_m * s +
         alpha * std::sqrt(m_red_kg * k_hertz) * std::sqrt(s) * closing_speed_m_s;
}

struct HertzCollision {
  double restitution = 1.0;  // -y'(end)
  double duration = 0.0;     // dimensionless duration T*
};
// Integrates the dimensionless damped Hertz collision (RK4, fine steps). Elastic: T* = 3.2180.
HertzCollision hertz_dimensionless_collision(double alpha);
// alpha giving restitution e in (0, 1] (bisection on hertz_dimensionless_collision; e = 1 -> 0).
double hertz_alpha_for_restitution(double e);
// Dimensionless duration of the elastic Hertz impact, 2 int_0^ymax dy / sqrt(1 - 4/5 y^2.5) with
// ymax = (5/4)^(2/5); equals 2.868 / (3/4)^(2/5) (Johnson 1985, eq. 11.24, in our time scale).
inline constexpr double hertz_elastic_duration = 3.2180;
// Time scale of the dimensionless problem: tau = (m / K)^(2/5) v^(-1/5); t_c = T* tau.
inline double hertz_time_scale_s(double k_hertz, double m_red_kg, double impact_speed_m_s) {
  return std::pow(m_red_kg / k_hertz, 0.4) * std::pow(impact_speed_m_s, -0.2);
}

// ---- Tangential: spring with history, dashpot and Coulomb slider (Cundall & Strack 1979) ----

// Removes the normal component of a history vector and restores its length (the contact plane
// has turned since the last step; LAMMPS granular and Schwartz et al. 2012 sec. 2.2 rotate it).
inline void rotate_into_plane(Vec3& history, const Vec3& n) {
  const double len2 = history.squaredNorm();
  if (len2 == 0.0) return;
  history -= history.dot(n) * n;
  const double new2 = history.squaredNorm();
  if (new2 > 0.0) history *= std::sqrt(len2 / new2);
}

// Updates the tangential spring displacement s (m, in the tangent plane) with the tangential
// relative velocity v_t over dt and returns the tangential force on i. Sticking: F = -k s - c v_t.
// Sliding (|F| > mu f_n): F = mu f_n along the trial direction, the dashpot is dropped and the
// spring is reset to carry exactly that force, so the slider never stores more than
// (mu f_n)^2 / 2k and cannot give back energy it did not take (the grazing-incidence energy gain
// seen in LAMMPS came from rescaling a spring that included the dashpot force).
inline Vec3 tangential_force(Vec3& s, const Vec3& n, const Vec3& v_t, double dt_s, double k_t,
                             double c_t, double mu, double f_n_load, bool* sliding = nullptr) {
  rotate_into_plane(s, n);
  s += v_t * dt_s;
  Vec3 f = -k_t * s - c_t * v_t;
  const double limit = mu * (f_n_load > 0.0 ? f_n_load : 0.0);
  const double f2 = f.squaredNorm();
  const bool slide = f2 > limit * limit;
  if (slide) {
    if (f2 > 0.0) {
      f *= limit / std::sqrt(f2);
    }
    s = (k_t > 0.0) ? Vec3(-f / k_t) : Vec3::Zero();
  }
  if (sliding) *sliding = slide;
  return f;
}

// ---- Rolling and twisting: spring-dashpot-slider (Zhang et al. 2017, after Jiang et al. 2015)
// Stiffness and damping from the normal / tangential ones over a contact disc of radius
// a = beta R*: k_R = k_n a^2 / 4, c_R = c_n a^2 / 4, k_T = k_t a^2 / 2, c_T = c_t a^2 / 2;
// sliders |M_R| <= mu_R a f_n, |M_T| <= mu_T a f_n.

inline double rolling_stiffness(double k_n, double contact_radius_m) {
  return 0.25 * k_n * contact_radius_m * contact_radius_m;
}
inline double twisting_stiffness(double k_t, double contact_radius_m) {
  return 0.5 * k_t * contact_radius_m * contact_radius_m;
}

// theta_r: accumulated relative rolling angle (rad, tangent plane); w_rel = omega_i - omega_j.
// Returns the rolling torque on i (j gets the opposite).
inline Vec3 rolling_torque(Vec3& theta_r, const Vec3& n, const Vec3& w_rel, double dt_s, double k_r,
                           double c_r, double m_max) {
  rotate_into_plane(theta_r, n);
  const Vec3 w_r = w_rel - w_rel.dot(n) * n;
  theta_r += w_r * dt_s;
  Vec3 m = -k_r * theta_r - c_r * w_r;
  const double m2 = m.squaredNorm();
  if (m2 > m_max * m_max) {
    m *= m_max / std::sqrt(m2);
    theta_r = (k_r > 0.0) ? Vec3(-m / k_r) : Vec3::Zero();
  }
  return m;
}

// theta_t: accumulated relative twist angle (rad) about n. Returns the twisting torque on i.
inline Vec3 twisting_torque(double& theta_t, const Vec3& n, const Vec3& w_rel, double dt_s,
                            double k_tw, double c_tw, double m_max) {
  const double w_t = w_rel.dot(n);
  theta_t += w_t * dt_s;
  double m = -k_tw * theta_t - c_tw * w_t;
  if (std::abs(m) > m_max) {
    m = std::copysign(m_max, m);
    theta_t = (k_tw > 0.0) ? -m / k_tw : 0.0;
  }
  return m * n;
}

// ---- Cohesion: DMT pull-off force (Derjaguin, Muller & Toporov 1975), constant while touching:
// F_c = 2 pi W R* with the work of adhesion W = 2 gamma; pulls i towards j (along +n).
inline double cohesion_force_n(double surface_energy_j_m2, double r_star_m) {
  return 4.0 * std::numbers::pi * surface_energy_j_m2 * r_star_m;
}

}  // namespace aosat::twin::kernels
