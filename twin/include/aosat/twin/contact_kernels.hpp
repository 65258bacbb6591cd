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

// The springs with history (tangential, rolling, twisting) add rate x dt each step with the rate
// predicted at the force time t_{n+1} (engine_impl.hpp vp): a right Riemann sum of the rate, half
// a step ahead of the displacement the drift made, which acts as an extra dashpot k dt / 2 and
// made the spring's restitution first order in dt (undamped sticking impact: 0.966 at dt =
// t_c/50, 0.996 at t_c/400). The force takes the half step back, F = spring - (c - k dt / 2) rate,
// which is second order (0.998 at t_c/50) and leaves the stored history as it was.
inline double spring_lead_corrected_damping(double c, double k_dt) {
  return c - 0.5 * k_dt;
}

// At a slider's limit (Coulomb, rolling, twisting) the contact is Cundall & Strack's rheology: a
// slider in series with a spring and its dashpot. While it slips, the spring-dashpot element
// carries the limited force F and deforms at its own rate, not at the contact's: with backward
// Euler over the step, k s_new + c_eff (s_new - s_old) / dt = -F, i.e. for a spring kept as its
// force h = -k s:  h_new = (k dt F + c_eff h_old) / (k dt + c_eff),  k dt + c_eff = k dt / 2 + c.
// Then, per step, the slip (trial minus new spring) is parallel to the trial force, so F does
// negative work on it, and the element's energy rises by at most the work F does on it: no
// energy enters the spring that the motion did not put there (the return mapping of
// elastoplasticity; Simo & Hughes 1998, *Computational Inelasticity*, ch. 1, applied to this
// rheology). Two rules were measured and dropped (issue 14): the spring alone set to carry the
// limit (h = F, this engine before issue 14) put the dashpot's share into the spring whenever the
// two pointed the same way (a 30 degree impact, e_n 1, e_t 0.8, mu_s 0.3: +2.0 % kinetic energy,
// tangential restitution 1.22); spring and dashpot on the contact's rate together carrying it
// (h = F + c v, Luding 2008, Granular Matter 10:235, and LAMMPS pair granular) fixed the impacts
// but, where the dashpot alone exceeds the limit, stored c|v| - limit in the spring against the
// motion, which a twisted sphere on the floor (e_t 0.2, mu_T 0.3) then spun back up with: its
// energy rose 12 % above the start.
template <class V>
inline V slip_reset(const V& force_limited, const V& spring_before, double k_dt, double c,
                    double c_eff) {
  const double den = 0.5 * k_dt + c;
  return den > 0.0 ? V((k_dt * force_limited + c_eff * spring_before) / den)
                   : V(0.0 * force_limited);
}

// The tangential spring is kept as its elastic force f_s (N, on i, in the tangent plane): the
// history is incremental, df_s = -k_t v_t dt, which is the classic displacement spring for a
// constant k_t and stays energy-consistent when k_t follows the contact (Mindlin, below; the
// incremental form of Thornton, Cummins & Cleary 2011 and LAMMPS `mindlin/force`).
// history_scale (<= 1) scales the history before the increment (Mindlin unloading, below).
// Sticking: F = f_s - c_eff v_t. Sliding (|F| > mu f_n): F = mu f_n along the trial force and
// the spring follows slip_reset.
inline Vec3 tangential_force(Vec3& f_s, const Vec3& n, const Vec3& v_t, double dt_s, double k_t,
                             double c_t, double mu, double f_n_load, double history_scale = 1.0,
                             bool* sliding = nullptr) {
  rotate_into_plane(f_s, n);
  const double k_dt = k_t * dt_s;
  const double c_eff = spring_lead_corrected_damping(c_t, k_dt);
  const Vec3 f_prev = f_s * history_scale;
  f_s = f_prev - k_dt * v_t;
  Vec3 f = f_s - c_eff * v_t;
  const double limit = mu * (f_n_load > 0.0 ? f_n_load : 0.0);
  const double f2 = f.squaredNorm();
  const bool slide = f2 > limit * limit;
  if (slide) {
    f *= (f2 > 0.0) ? limit / std::sqrt(f2) : 0.0;
    f_s = slip_reset(f, f_prev, k_dt, c_t, c_eff);
  }
  if (sliding) *sliding = slide;
  return f;
}

// ---- Tangential stiffness of the Hertz law: Mindlin (1949), no-slip, as LAMMPS pair granular
// `tangential mindlin`: k_t = 8 G* a, contact radius a = sqrt(R* overlap), effective shear
// modulus 1/G* = (2 - nu_i)/G_i + (2 - nu_j)/G_j with G = E / (2 (1 + nu)). For a small
// tangential displacement xi at fixed overlap, F_t = 8 G* a xi (Mindlin's closed form before
// micro-slip; Johnson 1985 eq. 7.30 in the limit F_t << mu F_n).
inline double mindlin_effective_shear_modulus_pa(double e_i, double nu_i, double e_j, double nu_j) {
  double inv = (2.0 - nu_i) / (e_i / (2.0 * (1.0 + nu_i)));
  if (e_j > 0.0) inv += (2.0 - nu_j) / (e_j / (2.0 * (1.0 + nu_j)));
  return 1.0 / inv;
}
inline double mindlin_stiffness_n_per_m(double g_star_pa, double r_star_m, double overlap_m) {
  return 8.0 * g_star_pa * std::sqrt(r_star_m) * std::sqrt(overlap_m);
}
// When the contact unloads its radius shrinks and the elastic tangential force is scaled with it,
// f_s *= a_now / a_before (Walton & Braun 1986; LAMMPS `mindlin_rescale/force`): the stored
// energy f_s^2 / 2 k_t then falls with a instead of rising as k_t drops. a_before is taken from
// the overlap one step earlier along the closing speed v_n (< 0 when unloading): that needs no
// extra history and errs by O(dt^2) only.
inline double mindlin_unloading_scale(double overlap_m, double closing_speed_m_s, double dt_s) {
  return closing_speed_m_s < 0.0 ? std::sqrt(overlap_m / (overlap_m - closing_speed_m_s * dt_s))
                                 : 1.0;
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
  const Vec3 theta_before = theta_r;
  theta_r += w_r * dt_s;
  const double k_dt = k_r * dt_s;
  const double c_eff = spring_lead_corrected_damping(c_r, k_dt);
  Vec3 m = -k_r * theta_r - c_eff * w_r;
  const double m2 = m.squaredNorm();
  if (m2 > m_max * m_max) {
    m *= m_max / std::sqrt(m2);
    // slip_reset on the spring's torque -k theta: theta = (c_eff theta_before - M dt) / den
    const double den = 0.5 * k_dt + c_r;
    theta_r = den > 0.0 ? Vec3((c_eff * theta_before - dt_s * m) / den) : Vec3::Zero();
  }
  return m;
}

// theta_t: accumulated relative twist angle (rad) about n. Returns the twisting torque on i.
inline Vec3 twisting_torque(double& theta_t, const Vec3& n, const Vec3& w_rel, double dt_s,
                            double k_tw, double c_tw, double m_max) {
  const double w_t = w_rel.dot(n);
  const double theta_before = theta_t;
  theta_t += w_t * dt_s;
  const double k_dt = k_tw * dt_s;
  const double c_eff = spring_lead_corrected_damping(c_tw, k_dt);
  double m = -k_tw * theta_t - c_eff * w_t;
  if (std::abs(m) > m_max) {
    m = std::copysign(m_max, m);
    const double den = 0.5 * k_dt + c_tw;  // slip_reset on -k theta
    theta_t = den > 0.0 ? (c_eff * theta_before - dt_s * m) / den : 0.0;
  }
  return m * n;
}

// ---- Cohesion: DMT pull-off force (Derjaguin, Muller & Toporov 1975), constant while touching:
// F_c = 2 pi W R* with the work of adhesion W = 2 gamma; pulls i towards j (along +n).
inline double cohesion_force_n(double surface_energy_j_m2, double r_star_m) {
  return 4.0 * std::numbers::pi * surface_energy_j_m2 * r_star_m;
}

}  // namespace aosat::twin::kernels
