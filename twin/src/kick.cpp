// Kick-drift pass on plain arrays (kick.hpp). Why not Eigen's Vector3d here: its 3-vectors are
// evaluated one grain at a time with 2-wide packets and shuffles (~300 instructions per grain in
// the rotating frame, 35 ns); the same arithmetic written per component vectorises across grains
// (4 grains per AVX2 instruction, picked at load time like pair_batch.cpp); without spin, where
// every component is updated alike, the flat arrays are kicked directly (kick_flat_avx2). Built
// with -ffp-contract=off: every lane rounds alike, so results do not depend on the CPU's clone.
// Equations (docs/twin_physics.md "Integration" and "Rotating frame"): with a = F/m + g + a_frame,
// alpha = tau/I - omega_dot, a half kick is v <- R_v (v + h/2 a) + h/2 a (Strang split around the
// exact Coriolis rotation R_v; R_w for the spin), or v <- v + h a without spin.
#include "kick.hpp"

#include <cmath>
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define AOSAT_KICK_FLAT_AVX2 1
#endif

namespace aosat::twin::detail {
namespace {

// always_inline: the loops must be compiled inside each clone of kick_grains.
template <bool kSpinning, bool kUniform, bool kClose, bool kOpen>
__attribute__((always_inline)) inline int kick_loop(const KickArrays& a, const KickConstants& k,
                                                    std::size_t i0, std::size_t i1) {
  // Locals: through the struct every store could alias the constants.
  const double om0 = k.om[0], om1 = k.om[1], om2 = k.om[2];
  const double od0 = k.omd[0], od1 = k.omd[1], od2 = k.omd[2];
  const double g0 = k.g[0], g1 = k.g[1], g2 = k.g[2];
  const double rv00 = k.rot_v[0], rv01 = k.rot_v[1], rv02 = k.rot_v[2];
  const double rv10 = k.rot_v[3], rv11 = k.rot_v[4], rv12 = k.rot_v[5];
  const double rv20 = k.rot_v[6], rv21 = k.rot_v[7], rv22 = k.rot_v[8];
  const double rw00 = k.rot_w[0], rw01 = k.rot_w[1], rw02 = k.rot_w[2];
  const double rw10 = k.rot_w[3], rw11 = k.rot_w[4], rw12 = k.rot_w[5];
  const double rw20 = k.rot_w[6], rw21 = k.rot_w[7], rw22 = k.rot_w[8];
  const double h = k.h, hh = 0.5 * k.h, two_h = 2.0 * k.h, lim2 = k.lim2;
  std::int64_t moved = 0;
  double* __restrict const xs = a.x_B_m;
  double* __restrict const vs = a.v_B_m_s;
  double* __restrict const ws = a.w_B_rad_s;
  double* __restrict const vps = a.vp_B_m_s;
  double* __restrict const wps = a.wp_B_rad_s;
  double* __restrict const sps = a.vp_speed_m_s;
  const double* __restrict const fs = a.f_B_n;
  const double* __restrict const taus = a.tau_B_nm;
  const double* __restrict const xrefs = a.x_ref_B_m;
  const double* __restrict const inv_ms = a.inv_m_per_kg;
  const double* __restrict const inv_is = a.inv_i_per_kg_m2;
  // The arrays are distinct std::vectors (never overlapping); GCC does not take __restrict on
  // these locals as proof and would not vectorise without ivdep.
#pragma GCC ivdep
  for (std::size_t i = i0; i < i1; ++i) {
    const std::size_t b = 3 * i;
    const double x0 = xs[b], x1 = xs[b + 1], x2 = xs[b + 2];
    double v0 = vs[b], v1 = vs[b + 1], v2 = vs[b + 2];
    double w0 = ws[b], w1 = ws[b + 1], w2 = ws[b + 2];
    const double im = inv_ms[i], ii = inv_is[i];
    double a0 = fs[b] * im, a1 = fs[b + 1] * im, a2 = fs[b + 2] * im;
    double al0 = taus[b] * ii, al1 = taus[b + 1] * ii, al2 = taus[b + 2] * ii;
    if constexpr (kUniform) {
      a0 += g0;
      a1 += g1;
      a2 += g2;
    }
    if constexpr (kSpinning) {
      // Centrifugal and Euler terms, -omega x (omega x r) - omega_dot x r (rotating_frame.hpp).
      const double c0 = om1 * x2 - om2 * x1, c1 = om2 * x0 - om0 * x2, c2 = om0 * x1 - om1 * x0;
      const double e0 = od1 * x2 - od2 * x1, e1 = od2 * x0 - od0 * x2, e2 = od0 * x1 - od1 * x0;
      a0 += -(om1 * c2 - om2 * c1) - e0;
      a1 += -(om2 * c0 - om0 * c2) - e1;
      a2 += -(om0 * c1 - om1 * c0) - e2;
      al0 -= od0;
      al1 -= od1;
      al2 -= od2;
    }
    const auto half_kick = [&]() __attribute__((always_inline)) {
      if constexpr (kSpinning) {
        const double u0 = v0 + hh * a0, u1 = v1 + hh * a1, u2 = v2 + hh * a2;
        v0 = (rv00 * u0 + rv01 * u1 + rv02 * u2) + hh * a0;
        v1 = (rv10 * u0 + rv11 * u1 + rv12 * u2) + hh * a1;
        v2 = (rv20 * u0 + rv21 * u1 + rv22 * u2) + hh * a2;
        const double q0 = w0 + hh * al0, q1 = w1 + hh * al1, q2 = w2 + hh * al2;
        w0 = (rw00 * q0 + rw01 * q1 + rw02 * q2) + hh * al0;
        w1 = (rw10 * q0 + rw11 * q1 + rw12 * q2) + hh * al1;
        w2 = (rw20 * q0 + rw21 * q1 + rw22 * q2) + hh * al2;
      } else {
        v0 += h * a0;
        v1 += h * a1;
        v2 += h * a2;
        w0 += h * al0;
        w1 += h * al1;
        w2 += h * al2;
      }
    };
    if constexpr (kClose) half_kick();
    if constexpr (kOpen) {
      const double s0 = v0, s1 = v1, s2 = v2, t0 = w0, t1 = w1, t2 = w2;
      half_kick();
      const double p0 = 2.0 * v0 - s0, p1 = 2.0 * v1 - s1, p2 = 2.0 * v2 - s2;
      const double n0 = x0 + two_h * v0, n1 = x1 + two_h * v1, n2 = x2 + two_h * v2;
      const double d0 = n0 - xrefs[b], d1 = n1 - xrefs[b + 1], d2 = n2 - xrefs[b + 2];
      // A 64-bit count, lane-sized like the doubles (an int |= of the comparison kept GCC from
      // vectorising the loop).
      moved += (d0 * d0 + d1 * d1 + d2 * d2 > lim2) ? 1 : 0;
      vps[b] = p0;
      vps[b + 1] = p1;
      vps[b + 2] = p2;
      wps[b] = 2.0 * w0 - t0;
      wps[b + 1] = 2.0 * w1 - t1;
      wps[b + 2] = 2.0 * w2 - t2;
      xs[b] = n0;
      xs[b + 1] = n1;
      xs[b + 2] = n2;
      sps[i] = std::sqrt(p0 * p0 + p1 * p1 + p2 * p2);
    }
    vs[b] = v0;
    vs[b + 1] = v1;
    vs[b + 2] = v2;
    ws[b] = w0;
    ws[b + 1] = w1;
    ws[b + 2] = w2;
  }
  return moved != 0 ? 1 : 0;
}

#ifdef AOSAT_KICK_FLAT_AVX2
// Per grain (x^2 + y^2) + z^2, as kick_loop adds them, from the squares of four grains' flat
// components (grain g in lanes 3g..3g+2 of s[0] s[1] s[2]): the x, y and z squares gathered.
__attribute__((target("avx2"), always_inline)) inline __m256d sum3(const __m256d* s) {
  const __m256d sx =
      _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(s[0], s[1], 0x4), s[2], 0x2), 0x6C);
  const __m256d sy =
      _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(s[0], s[1], 0x9), s[2], 0x4), 0xB1);
  const __m256d sz =
      _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(s[0], s[1], 0x2), s[2], 0x9), 0xC6);
  return _mm256_add_pd(_mm256_add_pd(sx, sy), sz);
}

// The kick without spin on the flat arrays (x, y, z of grain i at 3i..3i+2), four grains as three
// AVX2 vectors, every component being updated alike: the per-grain loop above had to
// de-interleave eleven 3-vector arrays and interleave five back, and its shuffles were most of
// its instructions (perf annotate on the jammed bed: the kick was 10 % of a step). Only the two
// per-grain sums of squares (skin check, |vp|) need a transpose here. The same IEEE operations in
// the same order as kick_loop (no FMA: built with -ffp-contract=off, and avx2 alone has none), so
// each grain's result is bit for bit kick_loop's (kick_test). Does the grains
// [i0, i0 + 4 floor((i1 - i0) / 4)).
template <bool kUniform, bool kClose, bool kOpen>
__attribute__((target("avx2"))) int kick_flat_avx2(const KickArrays& a, const KickConstants& k,
                                                   std::size_t i0, std::size_t i1) {
  const __m256d h = _mm256_set1_pd(k.h), two_h = _mm256_set1_pd(2.0 * k.h);
  const __m256d two = _mm256_set1_pd(2.0), lim2 = _mm256_set1_pd(k.lim2);
  // g by component for the vectors holding (x y z x), (y z x y) and (z x y z)
  const __m256d g_a = _mm256_setr_pd(k.g[0], k.g[1], k.g[2], k.g[0]);
  const __m256d g_b = _mm256_setr_pd(k.g[1], k.g[2], k.g[0], k.g[1]);
  const __m256d g_c = _mm256_setr_pd(k.g[2], k.g[0], k.g[1], k.g[2]);
  __m256d moved = _mm256_setzero_pd();
  for (std::size_t i = i0; i + 4 <= i1; i += 4) {
    const std::size_t e = 3 * i;
    // 1/m and 1/I of the four grains spread to their components: (0 0 0 1) (1 1 2 2) (2 3 3 3)
    const __m256d im = _mm256_loadu_pd(a.inv_m_per_kg + i);
    const __m256d ii = _mm256_loadu_pd(a.inv_i_per_kg_m2 + i);
    const __m256d im_q[3] = {_mm256_permute4x64_pd(im, 0x40), _mm256_permute4x64_pd(im, 0xA5),
                             _mm256_permute4x64_pd(im, 0xFE)};
    const __m256d ii_q[3] = {_mm256_permute4x64_pd(ii, 0x40), _mm256_permute4x64_pd(ii, 0xA5),
                             _mm256_permute4x64_pd(ii, 0xFE)};
    const __m256d g_q[3] = {g_a, g_b, g_c};
    __m256d d2[3], p2[3];
    for (int q = 0; q < 3; ++q) {
      const std::size_t o = e + 4 * std::size_t(q);
      __m256d acc = _mm256_mul_pd(_mm256_loadu_pd(a.f_B_n + o), im_q[q]);
      if constexpr (kUniform) acc = _mm256_add_pd(acc, g_q[q]);
      const __m256d alpha = _mm256_mul_pd(_mm256_loadu_pd(a.tau_B_nm + o), ii_q[q]);
      __m256d v = _mm256_loadu_pd(a.v_B_m_s + o);
      __m256d w = _mm256_loadu_pd(a.w_B_rad_s + o);
      if constexpr (kClose) {
        v = _mm256_add_pd(v, _mm256_mul_pd(h, acc));
        w = _mm256_add_pd(w, _mm256_mul_pd(h, alpha));
      }
      if constexpr (kOpen) {
        const __m256d v_before = v, w_before = w;
        v = _mm256_add_pd(v, _mm256_mul_pd(h, acc));
        w = _mm256_add_pd(w, _mm256_mul_pd(h, alpha));
        const __m256d p = _mm256_sub_pd(_mm256_mul_pd(two, v), v_before);
        const __m256d x_new = _mm256_add_pd(_mm256_loadu_pd(a.x_B_m + o), _mm256_mul_pd(two_h, v));
        const __m256d d = _mm256_sub_pd(x_new, _mm256_loadu_pd(a.x_ref_B_m + o));
        d2[q] = _mm256_mul_pd(d, d);
        p2[q] = _mm256_mul_pd(p, p);
        _mm256_storeu_pd(a.vp_B_m_s + o, p);
        _mm256_storeu_pd(a.wp_B_rad_s + o, _mm256_sub_pd(_mm256_mul_pd(two, w), w_before));
        _mm256_storeu_pd(a.x_B_m + o, x_new);
      }
      _mm256_storeu_pd(a.v_B_m_s + o, v);
      _mm256_storeu_pd(a.w_B_rad_s + o, w);
    }
    if constexpr (kOpen) {
      moved = _mm256_or_pd(moved, _mm256_cmp_pd(sum3(d2), lim2, _CMP_GT_OQ));
      _mm256_storeu_pd(a.vp_speed_m_s + i, _mm256_sqrt_pd(sum3(p2)));
    }
  }
  return _mm256_movemask_pd(moved) != 0 ? 1 : 0;
}

__attribute__((target("avx2"))) int kick_flat(const KickArrays& a, const KickConstants& k,
                                              std::size_t i0, std::size_t i1) {
  if (k.uniform) {
    if (k.close && k.open) return kick_flat_avx2<true, true, true>(a, k, i0, i1);
    if (k.close) return kick_flat_avx2<true, true, false>(a, k, i0, i1);
    if (k.open) return kick_flat_avx2<true, false, true>(a, k, i0, i1);
  } else {
    if (k.close && k.open) return kick_flat_avx2<false, true, true>(a, k, i0, i1);
    if (k.close) return kick_flat_avx2<false, true, false>(a, k, i0, i1);
    if (k.open) return kick_flat_avx2<false, false, true>(a, k, i0, i1);
  }
  return 0;
}

bool has_avx2() {
  // __builtin_cpu_init first: this may run before libgcc's own initialisation.
  static const bool avx2 = (__builtin_cpu_init(), __builtin_cpu_supports("avx2"));
  return avx2;
}
#endif

template <bool kSpinning, bool kUniform>
__attribute__((always_inline)) inline int kick_dispatch(const KickArrays& a, const KickConstants& k,
                                                        std::size_t i0, std::size_t i1) {
  if (k.close && k.open) return kick_loop<kSpinning, kUniform, true, true>(a, k, i0, i1);
  if (k.close) return kick_loop<kSpinning, kUniform, true, false>(a, k, i0, i1);
  if (k.open) return kick_loop<kSpinning, kUniform, false, true>(a, k, i0, i1);
  return 0;
}

// always_inline: compiled inside each clone of its callers.
__attribute__((always_inline)) inline int kick_runs(const KickArrays& a, const KickConstants& k,
                                                    std::size_t i0, std::size_t i1, bool flat) {
  // Runs of active grains (usually the whole range): frozen and removed grains are left out
  // between the runs instead of masked in the loop (a select on the state byte kept GCC from
  // vectorising it).
  int moved = 0;
  std::size_t i = i0;
  while (i < i1) {
    while (i < i1 && a.state[i] != 0) ++i;
    std::size_t end = i;
    while (end < i1 && a.state[end] == 0) ++end;
#ifdef AOSAT_KICK_FLAT_AVX2
    if (flat && end > i && !k.spinning && has_avx2()) {
      const std::size_t flat_end = i + (end - i) / 4 * 4;
      moved |= kick_flat(a, k, i, flat_end);
      i = flat_end;  // the last one to three grains below
    }
#else
    (void)flat;
#endif
    if (end > i) {
      if (k.spinning)
        moved |= k.uniform ? kick_dispatch<true, true>(a, k, i, end)
                           : kick_dispatch<true, false>(a, k, i, end);
      else
        moved |= k.uniform ? kick_dispatch<false, true>(a, k, i, end)
                           : kick_dispatch<false, false>(a, k, i, end);
    }
    i = end;
  }
  return moved;
}

}  // namespace

__attribute__((target_clones("avx2", "default"))) int kick_grains(const KickArrays& a,
                                                                  const KickConstants& k,
                                                                  std::size_t i0, std::size_t i1) {
  return kick_runs(a, k, i0, i1, /*flat=*/true);
}

__attribute__((target_clones("avx2", "default"))) int kick_grains_per_grain(const KickArrays& a,
                                                                            const KickConstants& k,
                                                                            std::size_t i0,
                                                                            std::size_t i1) {
  return kick_runs(a, k, i0, i1, /*flat=*/false);
}

}  // namespace aosat::twin::detail
