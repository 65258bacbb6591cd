// The batched grain-grain contact law (pair_batch.hpp): the arithmetic of evaluate_contact
// (contact_eval.hpp) and of the kernels it calls (contact_kernels.hpp, sources in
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

// always_inline: compiled inside each target clone of evaluate_pair_batch.
template <bool kHertz, bool kTangential, bool kRolling, bool kTwisting>
inline __attribute__((always_inline)) void evaluate(PairBatch& b, int n, double dt) {
#pragma omp simd
  for (int c = 0; c < n; ++c) {
    // Geometry (engine pair_phase1): n from i towards j, overlap, lever arms.
    const double dist = std::sqrt(b.dist2[c]);
    const double inv_dist = 1.0 / dist;
    const double nx = b.dx[c] * inv_dist, ny = b.dy[c] * inv_dist, nz = b.dz[c] * inv_dist;
    const double ri = b.r_i[c], rj = b.r_j[c];
    const double rs = ri + rj;
    const double overlap = rs - dist;
    const double r_star = ri * rj / rs;
    const double m_red = 1.0 / b.inv_m_sum[c];
    const double lever_i = ri - 0.5 * overlap, lever_j = rj - 0.5 * overlap;
    const double wix = b.wix[c], wiy = b.wiy[c], wiz = b.wiz[c];
    const double wjx = b.wjx[c], wjy = b.wjy[c], wjz = b.wjz[c];
    // v_rel = (v_i - v_j) + lever_i w_i x n + lever_j w_j x n
    const double vx = b.dvx[c] + lever_i * (wiy * nz - wiz * ny) + lever_j * (wjy * nz - wjz * ny);
    const double vy = b.dvy[c] + lever_i * (wiz * nx - wix * nz) + lever_j * (wjz * nx - wjx * nz);
    const double vz = b.dvz[c] + lever_i * (wix * ny - wiy * nx) + lever_j * (wjx * ny - wjy * nx);
    const double wrx = wix - wjx, wry = wiy - wjy, wrz = wiz - wjz;

    // Normal force with the dashpot averaged over the step interval (contact_eval.hpp).
    const double v_n = vx * nx + vy * ny + vz * nz;
    const double half = 0.5 * dt * std::abs(v_n);
    const bool touching = overlap > 0.0;
    const bool partial = overlap < half;
    const double weight = partial ? (overlap + half) / (2.0 * half) : 1.0;
    const double sqrt_m_red = std::sqrt(m_red);
    double f_n, c_n, k_n;
    if constexpr (kHertz) {
      const double overlap_pos = touching ? overlap : 0.0;
      const double sqrt_overlap = std::sqrt(overlap_pos);
      // overlap^(1/4), or its mean over the part of the interval in contact (both 0 apart)
      const double quarter_partial = std::sqrt(std::sqrt(overlap + half)) / 1.25;
      const double quarter_point = std::sqrt(sqrt_overlap);
      const double d_quarter = partial ? quarter_partial : quarter_point;
      const double k_h = 4.0 / 3.0 * b.e_star[c] * std::sqrt(r_star);  // hertz_stiffness
      const double el = k_h * overlap_pos * sqrt_overlap;              // 0 unless touching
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
    const double cohesion_n = b.cohesion_per_r_star[c] * r_star;  // loaded in every lane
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
      // tangential_force: rotate the spring into the contact plane, stretch, Coulomb slider.
      const double vtx = vx - v_n * nx, vty = vy - v_n * ny, vtz = vz - v_n * nz;
      const double c_t = b.c_t_per_sqrt_m[c] * sqrt_m_red;
      const double k_t = b.k_t[c];
      const double len2 = s0x * s0x + s0y * s0y + s0z * s0z;
      const double sn = s0x * nx + s0y * ny + s0z * nz;
      double sx = s0x - sn * nx, sy = s0y - sn * ny, sz = s0z - sn * nz;
      const double new2 = sx * sx + sy * sy + sz * sz;
      const double restore = (len2 > 0.0 && new2 > 0.0) ? std::sqrt(len2 / new2) : 1.0;
      sx = sx * restore + vtx * dt;
      sy = sy * restore + vty * dt;
      sz = sz * restore + vtz * dt;
      double ftx = -k_t * sx - c_t * vtx, fty = -k_t * sy - c_t * vty, ftz = -k_t * sz - c_t * vtz;
      const double limit = b.mu_s[c] * load;
      const double f2 = ftx * ftx + fty * fty + ftz * ftz;
      const bool slide = f2 > limit * limit;
      // Not overlapping (dashpot share only): no friction, history kept as it was.
      const double scale = touching ? ((slide && f2 > 0.0) ? limit / std::sqrt(f2) : 1.0) : 0.0;
      ftx *= scale;
      fty *= scale;
      ftz *= scale;
      const double inv_k_t = k_t > 0.0 ? 1.0 / k_t : 0.0;  // slider resets the spring
      const double nsx = slide ? -ftx * inv_k_t : sx;
      const double nsy = slide ? -fty * inv_k_t : sy;
      const double nsz = slide ? -ftz * inv_k_t : sz;
      out_sx = touching ? nsx : s0x;
      out_sy = touching ? nsy : s0y;
      out_sz = touching ? nsz : s0z;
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
        const double len2 = th0x * th0x + th0y * th0y + th0z * th0z;
        const double tn = th0x * nx + th0y * ny + th0z * nz;
        double thx = th0x - tn * nx, thy = th0y - tn * ny, thz = th0z - tn * nz;
        const double new2 = thx * thx + thy * thy + thz * thz;
        const double restore = (len2 > 0.0 && new2 > 0.0) ? std::sqrt(len2 / new2) : 1.0;
        const double wn = wrx * nx + wry * ny + wrz * nz;
        const double wtx = wrx - wn * nx, wty = wry - wn * ny, wtz = wrz - wn * nz;
        thx = thx * restore + wtx * dt;
        thy = thy * restore + wty * dt;
        thz = thz * restore + wtz * dt;
        double mx = -k_r * thx - c_r * wtx, my = -k_r * thy - c_r * wty,
               mz = -k_r * thz - c_r * wtz;
        const double m_max = b.mu_r[c] * a * load;
        const double m2 = mx * mx + my * my + mz * mz;
        const bool slide = m2 > m_max * m_max;
        const double scale = touching ? (slide ? m_max / std::sqrt(m2) : 1.0) : 0.0;
        mx *= scale;
        my *= scale;
        mz *= scale;
        const double inv_k_r = k_r > 0.0 ? 1.0 / k_r : 0.0;
        const double nrx = slide ? -mx * inv_k_r : thx;
        const double nry = slide ? -my * inv_k_r : thy;
        const double nrz = slide ? -mz * inv_k_r : thz;
        out_rx = touching ? nrx : th0x;
        out_ry = touching ? nry : th0y;
        out_rz = touching ? nrz : th0z;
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
        double mt = -k_tw * theta - c_tw * w_t;
        const double m_max = b.mu_t[c] * a * load;
        const bool slide = std::abs(mt) > m_max;
        mt = touching ? (slide ? std::copysign(m_max, mt) : mt) : 0.0;
        const double inv_k_tw = k_tw > 0.0 ? 1.0 / k_tw : 0.0;
        const double ntt = slide ? -mt * inv_k_tw : theta;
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

template <bool kHertz, bool kTangential>
inline __attribute__((always_inline)) void evaluate_spin(PairBatch& b, int n, double dt,
                                                         bool rolling, bool twisting) {
  if (rolling && twisting)
    evaluate<kHertz, kTangential, true, true>(b, n, dt);
  else if (rolling)
    evaluate<kHertz, kTangential, true, false>(b, n, dt);
  else if (twisting)
    evaluate<kHertz, kTangential, false, true>(b, n, dt);
  else
    evaluate<kHertz, kTangential, false, false>(b, n, dt);
}

}  // namespace

// Two builds of the loop, chosen at load time by the CPU (GCC/Clang function multi-versioning):
// 4-wide AVX2 where the CPU has it, else the portable 2-wide SSE2. No FMA (-ffp-contract=off),
// so both give the same bits.
__attribute__((target_clones("avx2", "default"))) void evaluate_pair_batch(PairBatch& b, int n,
                                                                           double dt_s,
                                                                           PairBatchFlags fl) {
  if (fl.hertz) {
    if (fl.tangential)
      evaluate_spin<true, true>(b, n, dt_s, fl.rolling, fl.twisting);
    else
      evaluate_spin<true, false>(b, n, dt_s, fl.rolling, fl.twisting);
  } else {
    if (fl.tangential)
      evaluate_spin<false, true>(b, n, dt_s, fl.rolling, fl.twisting);
    else
      evaluate_spin<false, false>(b, n, dt_s, fl.rolling, fl.twisting);
  }
}

}  // namespace aosat::twin::detail
