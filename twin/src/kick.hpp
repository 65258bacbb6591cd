// The kick-drift pass of the leapfrog over a range of grains (engine.cpp kick_range), written on
// plain arrays so the compiler vectorises it across grains (private to the engine).
#pragma once

#include <cstddef>
#include <cstdint>

namespace aosat::twin::detail {

// The grain arrays the pass reads and writes, each 3 doubles per grain (x, y, z) except the
// scalars. Grains whose state is not 0 (active) are left as they are.
struct KickArrays {
  double* x_B_m;
  double* v_B_m_s;
  double* w_B_rad_s;
  double* vp_B_m_s;    // velocity predicted at the force time (written when opening)
  double* wp_B_rad_s;  // spin likewise
  double* vp_speed_m_s;
  const double* f_B_n;
  const double* tau_B_nm;
  const double* x_ref_B_m;  // positions at the last neighbour build (skin check)
  const double* inv_m_per_kg;
  const double* inv_i_per_kg_m2;
  const std::uint8_t* state;  // GrainState
};

// The step's constants (Engine::Impl::kick_step): rot_v, rot_w row-major.
struct KickConstants {
  double om[3], omd[3], g[3];
  double rot_v[9], rot_w[9];
  double h, lim2;  // half step (s); (skin / 2)^2 (m^2)
  bool spinning, uniform, close, open;
};

// Kicks grains [i0, i1): the closing half kick (close), then the opening half kick, the drift
// over the whole step and the skin check (open). Returns 1 if a grain left half the skin.
int kick_grains(const KickArrays& a, const KickConstants& k, std::size_t i0, std::size_t i1);

// The same, one grain per lane only (never the flat AVX2 path that kick_grains takes without
// spin): the reference the flat path must match bit for bit (kick_test).
int kick_grains_per_grain(const KickArrays& a, const KickConstants& k, std::size_t i0,
                          std::size_t i1);

}  // namespace aosat::twin::detail
