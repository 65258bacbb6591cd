// Grain-grain and grain-wall contacts evaluated in batches, structure of arrays (engine private).
//
// Why not evaluate_contact (contact_eval.hpp) one contact at a time: one contact is
// a long chain of dependent square roots and divisions with a dozen data-dependent branches, and
// it is several hundred instructions long, so the CPU cannot overlap one contact with the next;
// on a jammed bed that left the core waiting most of the time (measured: ~57 ns per contact, and
// as much again for the branchy rejection of the candidates that do not touch). Here the
// candidates of a block are first filtered without branches, the touching ones gathered into
// the arrays below, and the contact law runs as one loop over the batch whose iterations are
// independent, branch-free (selects) and vectorised. The law is the same as evaluate_contact's,
// operation for operation (pair_batch_test checks the two agree to round-off on random contacts).
// The walls use the same loop (wall_range fills a batch per thread; measured on the peer's jammed
// bed, 3,700 wall contacts: ~40 ns per contact one at a time).
#pragma once

#include <cstdint>

namespace aosat::twin::detail {

constexpr int kPairBatch = 64;  // contacts per batch: ~26 KB of arrays, stays in L1/L2

struct PairBatch {
  // ---- candidates that passed the distance filter (pair_phase1's first pass)
  std::uint32_t cand_k[kPairBatch], cand_i[kPairBatch];
  double cand_dx[kPairBatch], cand_dy[kPairBatch], cand_dz[kPairBatch], cand_dist2[kPairBatch];

  // ---- contacts: inputs (d = x_j - x_i; dv = v_i - v_j at the force time). A grain-wall batch
  // (PairBatchFlags::wall) holds the unit normal from the grain towards the wall in dx, dy, dz,
  // the overlap in wall_overlap_m, m_i in wall_m_red_kg and v_i - v_wall in dv; the j fields are
  // not read (a wall does not spin and its contact point is on its surface).
  std::uint32_t k[kPairBatch], i[kPairBatch], j[kPairBatch];
  alignas(64) double dx[kPairBatch], dy[kPairBatch], dz[kPairBatch], dist2[kPairBatch];
  // 1/m_i + 1/m_j, a frozen grain counting as infinitely heavy: m_red = 1 / inv_m_sum
  alignas(64) double r_i[kPairBatch], r_j[kPairBatch], inv_m_sum[kPairBatch];
  alignas(64) double wall_overlap_m[kPairBatch], wall_m_red_kg[kPairBatch];
  alignas(64) double dvx[kPairBatch], dvy[kPairBatch], dvz[kPairBatch];
  alignas(64) double wix[kPairBatch], wiy[kPairBatch], wiz[kPairBatch];
  alignas(64) double wjx[kPairBatch], wjy[kPairBatch], wjz[kPairBatch];
  // pair constants (PairRuntime, gathered so the loop reads arrays only; with one material they
  // are filled once for every lane and uniform_pairs is set)
  bool uniform_pairs = false;
  alignas(64) double k_n[kPairBatch], c_n_per_sqrt_m[kPairBatch];
  alignas(64) double k_t[kPairBatch], c_t_per_sqrt_m[kPairBatch], mu_s[kPairBatch];
  alignas(64) double g_star[kPairBatch], mindlin_alpha_t[kPairBatch];  // Mindlin law
  alignas(64) double e_star[kPairBatch], hertz_alpha[kPairBatch];
  alignas(64) double k_ref[kPairBatch], c_ref_per_sqrt_m[kPairBatch];
  alignas(64) double beta[kPairBatch], mu_r[kPairBatch], mu_t[kPairBatch];
  alignas(64) double cohesion_per_r_star[kPairBatch];  // 4 pi gamma, 0 when off (N/m)
  // ---- contact history, in and out (tangential spring force, rolling and twisting angles)
  alignas(64) double sx[kPairBatch], sy[kPairBatch], sz[kPairBatch];
  alignas(64) double rx[kPairBatch], ry[kPairBatch], rz[kPairBatch], tt[kPairBatch];
  // ---- outputs: force on i, torques on i and j
  alignas(64) double fx[kPairBatch], fy[kPairBatch], fz[kPairBatch];
  alignas(64) double tix[kPairBatch], tiy[kPairBatch], tiz[kPairBatch];
  alignas(64) double tjx[kPairBatch], tjy[kPairBatch], tjz[kPairBatch];
};

struct PairBatchFlags {
  bool hertz, tangential, rolling, twisting;
  bool wall = false;  // grain-wall contacts (the wall_* inputs above)
  // false: every lane's cohesion_per_r_star is 0, so a linear law without rolling or twisting
  // skips r_star = r_i r_j / (r_i + r_j) (its only use then: a division per contact saved)
  bool cohesion = true;
  bool mindlin = false;  // Hertz law: Mindlin tangential stiffness (else constant k_t)
};

// 1 / k for a spring of stiffness k, 0 for no spring (the slider's history reset).
inline double spring_compliance(double k) {
  return k > 0.0 ? 1.0 / k : 0.0;
}

// Evaluates contacts [0, n) of the batch with time step dt_s (grain-grain, or grain-wall with
// flags.wall: then the geometry is evaluate_contact's for a wall, lever_i = r_i - overlap): fills
// the outputs and updates the history arrays in place (unchanged where the pair does not overlap:
// dashpot share only).
void evaluate_pair_batch(PairBatch& b, int n, double dt_s, PairBatchFlags flags);

}  // namespace aosat::twin::detail
