// The batched contact law, grain-grain and grain-wall (pair_batch.hpp): the arithmetic of
// evaluate_contact (contact_eval.hpp) and of the kernels it calls (contact_kernels.hpp, sources in
// docs/twin_physics.md), written as one branch-free loop over a batch so the compiler vectorises
// it. Every `if` of the scalar code is a select here; masked lanes may compute a NaN that is then
// discarded, never stored. Built with -ffp-contract=off and -fno-trapping-math (a select whose
// arms divide can then be vectorised; no exception is ever trapped): vector and scalar lanes then
// do the same IEEE operations, so a contact's result does not depend on where it falls in a batch
// (the engine's bit-identical reruns at any thread count rely on that).
#include "pair_batch.hpp"

#include <cmath>
#include <numbers>

namespace aosat::twin::detail {
namespace {

// The rolling spring-dashpot-slider (kernels::rolling_torque): the angle history h0 is turned
// into the plane normal to n keeping its length, stretched by rate dt; the output is
// -k h - c rate, capped at |out| <= limit, the spring then reset so that spring and dashpot
// together carry the cap. Not touching (dashpot share only): output 0, history unchanged.
// Selects only, no branches.
struct PlaneSpring {
  double out_x, out_y, out_z;     // force (N) or torque (N m) on i
  double hist_x, hist_y, hist_z;  // updated history
};
inline __attribute__((always_inline)) PlaneSpring plane_spring(
    double h0x, double h0y, double h0z, double nx, double ny, double nz, double rate_x,
    double rate_y, double rate_z, double dt, double k, double c, double limit, bool touching) {
  const double len2 = h0x * h0x + h0y * h0y + h0z * h0z;
  const double hn = h0x * nx + h0y * ny + h0z * nz;
  double hx = h0x - hn * nx, hy = h0y - hn * ny, hz = h0z - hn * nz;
  const double new2 = hx * hx + hy * hy + hz * hz;
  const double restore = (len2 > 0.0 && new2 > 0.0) ? std::sqrt(len2 / new2) : 1.0;
  const double px = hx * restore, py = hy * restore, pz = hz * restore;  // before the step
  hx = px + rate_x * dt;
  hy = py + rate_y * dt;
  hz = pz + rate_z * dt;
  const double k_dt = k * dt;
  const double c_eff = c - 0.5 * k_dt;  // kernels::spring_lead_corrected_damping
  const double den = 0.5 * k_dt + c;    // kernels::slip_reset
  double ox = -k * hx - c_eff * rate_x, oy = -k * hy - c_eff * rate_y,
         oz = -k * hz - c_eff * rate_z;
  const double o2 = ox * ox + oy * oy + oz * oz;
  const bool slide = o2 > limit * limit;
  const double scale = touching ? ((slide && o2 > 0.0) ? limit / std::sqrt(o2) : 1.0) : 0.0;
  ox *= scale;
  oy *= scale;
  oz *= scale;
  PlaneSpring r;
  r.out_x = ox;
  r.out_y = oy;
  r.out_z = oz;
  const bool reset = den > 0.0;
  r.hist_x = touching ? (slide ? (reset ? (c_eff * px - dt * ox) / den : 0.0) : hx) : h0x;
  r.hist_y = touching ? (slide ? (reset ? (c_eff * py - dt * oy) / den : 0.0) : hy) : h0y;
  r.hist_z = touching ? (slide ? (reset ? (c_eff * pz - dt * oz) / den : 0.0) : hz) : h0z;
  return r;
}

// The tangential spring-dashpot-slider (kernels::tangential_force): the history h0 is the spring's
// force, turned into the plane normal to n keeping its length, scaled by history_scale (Mindlin
// unloading) and incremented by -k rate dt; the output is h - c rate, capped at |out| <= limit,
// the spring then reset so that spring and dashpot together carry the cap (h = out + c rate).
// Not touching: output 0, history unchanged. Selects only, no branches.
inline __attribute__((always_inline)) PlaneSpring force_spring(
    double h0x, double h0y, double h0z, double nx, double ny, double nz, double rate_x,
    double rate_y, double rate_z, double dt, double k, double c, double limit, double history_scale,
    bool touching) {
  const double len2 = h0x * h0x + h0y * h0y + h0z * h0z;
  const double hn = h0x * nx + h0y * ny + h0z * nz;
  double hx = h0x - hn * nx, hy = h0y - hn * ny, hz = h0z - hn * nz;
  const double new2 = hx * hx + hy * hy + hz * hz;
  const double restore = (len2 > 0.0 && new2 > 0.0) ? std::sqrt(len2 / new2) : 1.0;
  const double k_dt = k * dt;
  const double c_eff = c - 0.5 * k_dt;  // kernels::spring_lead_corrected_damping
  const double den = 0.5 * k_dt + c;    // kernels::slip_reset
  // the history before this step's increment
  const double px = hx * restore * history_scale, py = hy * restore * history_scale,
               pz = hz * restore * history_scale;
  hx = px - k_dt * rate_x;
  hy = py - k_dt * rate_y;
  hz = pz - k_dt * rate_z;
  double ox = hx - c_eff * rate_x, oy = hy - c_eff * rate_y, oz = hz - c_eff * rate_z;
  const double o2 = ox * ox + oy * oy + oz * oz;
  const bool slide = o2 > limit * limit;
  const double scale = touching ? (slide ? limit / std::sqrt(o2) : 1.0) : 0.0;
  ox *= scale;
  oy *= scale;
  oz *= scale;
  PlaneSpring r;
  r.out_x = ox;
  r.out_y = oy;
  r.out_z = oz;
  const bool reset = den > 0.0;
  r.hist_x = touching ? (slide ? (reset ? (k_dt * ox + c_eff * px) / den : 0.0) : hx) : h0x;
  r.hist_y = touching ? (slide ? (reset ? (k_dt * oy + c_eff * py) / den : 0.0) : hy) : h0y;
  r.hist_z = touching ? (slide ? (reset ? (k_dt * oz + c_eff * pz) / den : 0.0) : hz) : h0z;
  return r;
}

// always_inline: compiled inside each target clone of evaluate_pair_batch.
// kRStar false: r_star is not needed (linear law, no rolling, twisting or cohesion).
// kMindlin: the Hertz law's tangential stiffness follows the contact (kernels, Mindlin).
template <bool kWall, bool kHertz, bool kTangential, bool kRolling, bool kTwisting,
          bool kRStar = true, bool kMindlin = false>
inline __attribute__((always_inline)) void evaluate(PairBatch& b, int n, double dt) {
#pragma omp simd
  for (int c = 0; c < n; ++c) {
    const double ri = b.r_i[c];
    const double wix = b.wix[c], wiy = b.wiy[c], wiz = b.wiz[c];
    double nx, ny, nz, overlap, r_star, m_red, lever_i, lever_j, vx, vy, vz, wrx, wry, wrz;
    if constexpr (kWall) {
      // Grain-wall (engine wall_range): the wall as an infinitely heavy, infinitely large body
      // whose contact point is on its surface.
      nx = b.dx[c];
      ny = b.dy[c];
      nz = b.dz[c];
      overlap = b.wall_overlap_m[c];
      r_star = ri;
      m_red = b.wall_m_red_kg[c];
      lever_i = ri - overlap;
      lever_j = 0.0;
      // v_rel = (v_i - v_wall) + lever_i w_i x n
      vx = b.dvx[c] + lever_i * (wiy * nz - wiz * ny);
      vy = b.dvy[c] + lever_i * (wiz * nx - wix * nz);
      vz = b.dvz[c] + lever_i * (wix * ny - wiy * nx);
      wrx = wix;
      wry = wiy;
      wrz = wiz;
    } else {
      // Geometry (engine pair_phase1): n from i towards j, overlap, lever arms.
      const double dist = std::sqrt(b.dist2[c]);
      const double inv_dist = 1.0 / dist;
      nx = b.dx[c] * inv_dist;
      ny = b.dy[c] * inv_dist;
      nz = b.dz[c] * inv_dist;
      const double rj = b.r_j[c];
      const double rs = ri + rj;
      overlap = rs - dist;
      r_star = kRStar ? ri * rj / rs : 0.0;
      m_red = 1.0 / b.inv_m_sum[c];
      lever_i = ri - 0.5 * overlap;
      lever_j = rj - 0.5 * overlap;
      const double wjx = b.wjx[c], wjy = b.wjy[c], wjz = b.wjz[c];
      // v_rel = (v_i - v_j) + lever_i w_i x n + lever_j w_j x n
      vx = b.dvx[c] + lever_i * (wiy * nz - wiz * ny) + lever_j * (wjy * nz - wjz * ny);
      vy = b.dvy[c] + lever_i * (wiz * nx - wix * nz) + lever_j * (wjz * nx - wjx * nz);
      vz = b.dvz[c] + lever_i * (wix * ny - wiy * nx) + lever_j * (wjx * ny - wjy * nx);
      wrx = wix - wjx;
      wry = wiy - wjy;
      wrz = wiz - wjz;
    }

    // Normal force with the dashpot averaged over the step interval (contact_eval.hpp).
    const double v_n = vx * nx + vy * ny + vz * nz;
    const double half = 0.5 * dt * std::abs(v_n);
    const bool touching = overlap > 0.0;
    const bool partial = overlap < half;
    const double weight = partial ? (overlap + half) / (2.0 * half) : 1.0;
    const double sqrt_m_red = std::sqrt(m_red);
    double f_n, c_n, k_n;
    double k_h = 0.0, overlap_pos = 0.0, sqrt_overlap = 0.0, quarter_point = 0.0;
    if constexpr (kHertz) {
      overlap_pos = touching ? overlap : 0.0;
      sqrt_overlap = std::sqrt(overlap_pos);
      // overlap^(1/4), or its mean over the part of the interval in contact (both 0 apart)
      const double quarter_partial = std::sqrt(std::sqrt(overlap + half)) / 1.25;
      quarter_point = std::sqrt(sqrt_overlap);
      const double d_quarter = partial ? quarter_partial : quarter_point;
      k_h = 4.0 / 3.0 * b.e_star[c] * std::sqrt(r_star);   // hertz_stiffness
      const double el = k_h * overlap_pos * sqrt_overlap;  // 0 unless touching
      f_n = el + weight * b.hertz_alpha[c] * std::sqrt(m_red * k_h) * d_quarter * v_n;
      k_n = b.k_ref[c];
      c_n = b.c_ref_per_sqrt_m[c] * sqrt_m_red;
    } else {
      k_n = b.k_n[c];
      c_n = b.c_n_per_sqrt_m[c] * sqrt_m_red;
      const double opened = overlap + half;
      const double el = overlap >= half ? k_n * overlap
                                        : (half > 0.0 ? k_n * opened * opened / (4.0 * half) : 0.0);
      f_n = el + weight * c_n * v_n;
    }
    // loaded in every lane; 0 without cohesion (then 0 * r_star, also when kRStar skipped it)
    const double cohesion_n = kRStar ? b.cohesion_per_r_star[c] * r_star : 0.0;
    const double f_total = f_n - (touching ? cohesion_n : 0.0);
    double fx = -f_total * nx, fy = -f_total * ny, fz = -f_total * nz;
    double tix = 0.0, tiy = 0.0, tiz = 0.0, tjx = 0.0, tjy = 0.0, tjz = 0.0;
    // History in; out unchanged unless a law below updates it. Every array is read and written in
    // every lane, at the ends of the loop: a store under a condition would stop vectorisation.
    const double s0x = b.sx[c], s0y = b.sy[c], s0z = b.sz[c];
    const double th0x = b.rx[c], th0y = b.ry[c], th0z = b.rz[c], theta0 = b.tt[c];
    double out_sx = s0x, out_sy = s0y, out_sz = s0z;
    double out_rx = th0x, out_ry = th0y, out_rz = th0z, out_tt = theta0;
    const double load = f_n > 0.0 ? f_n : 0.0;

    if constexpr (kTangential) {
      // tangential_force: Coulomb slider mu_s f_n
      const double vtx = vx - v_n * nx, vty = vy - v_n * ny, vtz = vz - v_n * nz;
      double c_t, k_t, history_scale;
      if constexpr (kHertz && kMindlin) {
        // mindlin_stiffness_n_per_m, the Tsuji-form dashpot, mindlin_unloading_scale
        k_t = 8.0 * b.g_star[c] * std::sqrt(r_star) * sqrt_overlap;
        c_t = b.mindlin_alpha_t[c] * std::sqrt(m_red * k_h) * quarter_point;
        history_scale = v_n < 0.0 ? std::sqrt(overlap_pos / (overlap_pos - v_n * dt)) : 1.0;
      } else {
        c_t = b.c_t_per_sqrt_m[c] * sqrt_m_red;
        k_t = b.k_t[c];
        history_scale = 1.0;
      }
      const PlaneSpring t = force_spring(s0x, s0y, s0z, nx, ny, nz, vtx, vty, vtz, dt, k_t, c_t,
                                         b.mu_s[c] * load, history_scale, touching);
      const double ftx = t.out_x, fty = t.out_y, ftz = t.out_z;
      out_sx = t.hist_x;
      out_sy = t.hist_y;
      out_sz = t.hist_z;
      fx += ftx;
      fy += fty;
      fz += ftz;
      const double ax = ny * ftz - nz * fty, ay = nz * ftx - nx * ftz, az = nx * fty - ny * ftx;
      tix += lever_i * ax;
      tiy += lever_i * ay;
      tiz += lever_i * az;
      tjx += lever_j * ax;
      tjy += lever_j * ay;
      tjz += lever_j * az;
    }
    if constexpr (kRolling || kTwisting) {
      const double a = b.beta[c] * r_star;  // contact radius
      if constexpr (kRolling) {
        // rolling_torque
        const double k_r = 0.25 * k_n * a * a;
        const double c_r = 0.25 * c_n * a * a;
        const double wn = wrx * nx + wry * ny + wrz * nz;
        const double wtx = wrx - wn * nx, wty = wry - wn * ny, wtz = wrz - wn * nz;
        const PlaneSpring m = plane_spring(th0x, th0y, th0z, nx, ny, nz, wtx, wty, wtz, dt, k_r,
                                           c_r, b.mu_r[c] * a * load, touching);
        const double mx = m.out_x, my = m.out_y, mz = m.out_z;
        out_rx = m.hist_x;
        out_ry = m.hist_y;
        out_rz = m.hist_z;
        tix += mx;
        tiy += my;
        tiz += mz;
        tjx -= mx;
        tjy -= my;
        tjz -= mz;
      }
      if constexpr (kTwisting) {
        // twisting_torque
        const double c_t = b.c_t_per_sqrt_m[c] * sqrt_m_red;
        const double k_tw = 0.5 * b.k_t[c] * a * a;
        const double c_tw = 0.5 * c_t * a * a;
        const double w_t = wrx * nx + wry * ny + wrz * nz;
        const double theta = theta0 + w_t * dt;
        const double k_tw_dt = k_tw * dt;
        const double c_tw_eff = c_tw - 0.5 * k_tw_dt;  // spring_lead_corrected_damping
        const double den_tw = 0.5 * k_tw_dt + c_tw;    // slip_reset
        double mt = -k_tw * theta - c_tw_eff * w_t;
        const double m_max = b.mu_t[c] * a * load;
        const bool slide = std::abs(mt) > m_max;
        mt = touching ? (slide ? std::copysign(m_max, mt) : mt) : 0.0;
        const double reset_tw = den_tw > 0.0 ? (c_tw_eff * theta0 - dt * mt) / den_tw : 0.0;
        const double ntt = slide ? reset_tw : theta;
        out_tt = touching ? ntt : theta0;
        tix += mt * nx;
        tiy += mt * ny;
        tiz += mt * nz;
        tjx -= mt * nx;
        tjy -= mt * ny;
        tjz -= mt * nz;
      }
    }
    b.sx[c] = out_sx;
    b.sy[c] = out_sy;
    b.sz[c] = out_sz;
    b.rx[c] = out_rx;
    b.ry[c] = out_ry;
    b.rz[c] = out_rz;
    b.tt[c] = out_tt;
    b.fx[c] = fx;
    b.fy[c] = fy;
    b.fz[c] = fz;
    b.tix[c] = tix;
    b.tiy[c] = tiy;
    b.tiz[c] = tiz;
    b.tjx[c] = tjx;
    b.tjy[c] = tjy;
    b.tjz[c] = tjz;
  }
}

template <bool kWall, bool kHertz, bool kTangential, bool kMindlin = false>
inline __attribute__((always_inline)) void evaluate_spin(PairBatch& b, int n, double dt,
                                                         bool rolling, bool twisting) {
  if (rolling && twisting)
    evaluate<kWall, kHertz, kTangential, true, true, true, kMindlin>(b, n, dt);
  else if (rolling)
    evaluate<kWall, kHertz, kTangential, true, false, true, kMindlin>(b, n, dt);
  else if (twisting)
    evaluate<kWall, kHertz, kTangential, false, true, true, kMindlin>(b, n, dt);
  else
    evaluate<kWall, kHertz, kTangential, false, false, true, kMindlin>(b, n, dt);
}

// The linear law without rolling, twisting or cohesion: without r_star.
template <bool kTangential>
inline __attribute__((always_inline)) void evaluate_linear_plain(PairBatch& b, int n, double dt) {
  evaluate<false, false, kTangential, false, false, false>(b, n, dt);
}

template <bool kWall>
inline __attribute__((always_inline)) void evaluate_law(PairBatch& b, int n, double dt,
                                                        PairBatchFlags fl) {
  if (fl.hertz) {
    if (fl.tangential && fl.mindlin)
      evaluate_spin<kWall, true, true, true>(b, n, dt, fl.rolling, fl.twisting);
    else if (fl.tangential)
      evaluate_spin<kWall, true, true>(b, n, dt, fl.rolling, fl.twisting);
    else
      evaluate_spin<kWall, true, false>(b, n, dt, fl.rolling, fl.twisting);
  } else if (!kWall && !fl.cohesion && !fl.rolling && !fl.twisting) {
    if (fl.tangential)
      evaluate_linear_plain<true>(b, n, dt);
    else
      evaluate_linear_plain<false>(b, n, dt);
  } else {
    if (fl.tangential)
      evaluate_spin<kWall, false, true>(b, n, dt, fl.rolling, fl.twisting);
    else
      evaluate_spin<kWall, false, false>(b, n, dt, fl.rolling, fl.twisting);
  }
}

}  // namespace

// Two builds of the loop, chosen at load time by the CPU (GCC/Clang function multi-versioning):
// 4-wide AVX2 where the CPU has it, else the portable 2-wide SSE2. No FMA (-ffp-contract=off),
// so both give the same bits.
__attribute__((target_clones("avx2", "default"))) void evaluate_pair_batch(PairBatch& b, int n,
                                                                           double dt_s,
                                                                           PairBatchFlags fl) {
  if (fl.wall)
    evaluate_law<true>(b, n, dt_s, fl);
  else
    evaluate_law<false>(b, n, dt_s, fl);
}

}  // namespace aosat::twin::detail
