// The batched contact law (twin/src/pair_batch.hpp, the engine's hot loop, for grain-grain and
// grain-wall contacts) against the one-contact reference evaluate_contact (contact_eval.hpp), on
// seeded random contacts covering every regime: overlapping and dashpot-only (within half a step
// of touching), first and last step of a contact, sticking and sliding, rolling and twisting
// sliders, cohesion. Forces, torques and the updated history must agree to round-off.
#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <vector>

#include "contact_eval.hpp"
#include "pair_batch.hpp"

using namespace aosat::twin;
using Vec3 = Eigen::Vector3d;

namespace {

PairRuntime make_pair(bool hertz) {
  PairRuntime pr;
  pr.p.k_n_n_per_m = 40.0;
  pr.p.e_n = 0.8;
  pr.p.mu_s = 0.5;
  pr.p.mu_r = 0.1;
  pr.p.mu_t = 0.05;
  pr.p.beta = 0.5;
  pr.p.surface_energy_j_m2 = 1e-4;
  pr.p.e_star_pa = 8.5e4;
  pr.p.hertz_alpha = hertz ? kernels::hertz_alpha_for_restitution(0.8) : 0.0;
  const double l = std::log(0.8);
  const double damp = -2.0 * l / std::sqrt(M_PI * M_PI + l * l);
  pr.damp_n = pr.damp_t = pr.damp_ref = damp;
  pr.k_t = 2.0 / 7.0 * pr.p.k_n_n_per_m;
  pr.k_ref = pr.p.k_n_n_per_m;
  pr.c_n_per_sqrt_m = damp * std::sqrt(pr.p.k_n_n_per_m);
  pr.c_t_per_sqrt_m = damp * std::sqrt(pr.k_t);
  pr.c_ref_per_sqrt_m = damp * std::sqrt(pr.k_ref);
  pr.p.g_star_pa = kernels::mindlin_effective_shear_modulus_pa(1.6e5, 0.25, 1.6e5, 0.25);
  pr.mindlin_alpha_t = pr.p.hertz_alpha;
  pr.cohesive = true;
  return pr;
}

struct Contact {
  Vec3 d, dv, wi, wj, s, th_r;
  double th_t, ri, rj, inv_m_sum, overlap, m_i;
};

// |a - b| within round-off of the larger of |a|, |b| and the typical size of the quantity.
bool close(const Vec3& a, const Vec3& b, double scale) {
  return (a - b).norm() <= 1e-11 * (std::max(a.norm(), b.norm()) + scale);
}

struct Coverage {
  int dashpot_only = 0, partial = 0, sliding = 0, rolling_slip = 0, twisting_slip = 0;
};

// Evaluates n random contacts both ways (grain-grain, or grain-wall: j is then a wall, d the
// unit normal towards it); returns the regimes seen.
Coverage compare(const detail::ContactFlags& fl, std::uint32_t seed, bool wall = false) {
  const double dt = 2e-5;
  const PairRuntime pr = make_pair(fl.hertz);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.0, 1.0);
  auto rand_vec = [&](double scale) { return Vec3(Vec3(u(rng), u(rng), u(rng)) * scale); };
  std::vector<Contact> cs;
  while (cs.size() < std::size_t(detail::kPairBatch)) {
    Contact c;
    c.ri = 0.5e-3 + 4.5e-3 * pos(rng);
    c.rj = 0.5e-3 + 4.5e-3 * pos(rng);
    // overlaps from -2 um (dashpot share only) to 4 % of the smaller radius
    const double overlap = -2e-6 + (0.04 * std::min(c.ri, c.rj) + 2e-6) * pos(rng) * pos(rng);
    c.d = rand_vec(1.0).normalized() * (c.ri + c.rj - overlap);
    c.overlap = overlap;
    c.dv = rand_vec(0.2 * pos(rng));
    c.wi = rand_vec(50.0 * pos(rng));
    c.wj = rand_vec(50.0 * pos(rng));
    // old history, sometimes beyond the slider (so it slides), or none
    const bool fresh = pos(rng) < 0.2;
    // the tangential history is the spring's force
    c.s = fresh ? Vec3(Vec3::Zero()) : Vec3(rand_vec(pr.k_t * 2e-5 * pos(rng)));
    c.th_r = fresh ? Vec3(Vec3::Zero()) : Vec3(rand_vec(0.05 * pos(rng)));
    c.th_t = fresh ? 0.0 : 0.05 * u(rng);
    const double rho = 3000.0;
    const double mi = rho * 4.0 / 3.0 * M_PI * std::pow(c.ri, 3);
    const double mj = rho * 4.0 / 3.0 * M_PI * std::pow(c.rj, 3);
    c.inv_m_sum = 1.0 / mi + 1.0 / mj;
    c.m_i = mi;
    // The engine passes only pairs that touch within half a step (pair_flush).
    const double v_n = c.dv.dot(c.d.normalized());
    if (overlap + 0.5 * dt * std::abs(v_n) <= 0.0) continue;
    cs.push_back(c);
  }

  auto b = std::make_unique<detail::PairBatch>();
  const double coh = fl.cohesion ? 4.0 * M_PI * pr.p.surface_energy_j_m2 : 0.0;
  for (int k = 0; k < detail::kPairBatch; ++k) {
    const Contact& c = cs[std::size_t(k)];
    const Vec3 d = wall ? Vec3(c.d.normalized()) : c.d;
    b->dx[k] = d.x();
    b->dy[k] = d.y();
    b->dz[k] = d.z();
    b->wall_overlap_m[k] = c.overlap;
    b->wall_m_red_kg[k] = c.m_i;
    b->dist2[k] = c.d.squaredNorm();
    b->r_i[k] = c.ri;
    b->r_j[k] = c.rj;
    b->inv_m_sum[k] = c.inv_m_sum;
    b->dvx[k] = c.dv.x();
    b->dvy[k] = c.dv.y();
    b->dvz[k] = c.dv.z();
    b->wix[k] = c.wi.x();
    b->wiy[k] = c.wi.y();
    b->wiz[k] = c.wi.z();
    b->wjx[k] = c.wj.x();
    b->wjy[k] = c.wj.y();
    b->wjz[k] = c.wj.z();
    b->k_n[k] = pr.p.k_n_n_per_m;
    b->c_n_per_sqrt_m[k] = pr.c_n_per_sqrt_m;
    b->k_t[k] = pr.k_t;
    b->g_star[k] = pr.p.g_star_pa;
    b->mindlin_alpha_t[k] = pr.mindlin_alpha_t;
    b->c_t_per_sqrt_m[k] = pr.c_t_per_sqrt_m;
    b->mu_s[k] = pr.p.mu_s;
    b->e_star[k] = pr.p.e_star_pa;
    b->hertz_alpha[k] = pr.p.hertz_alpha;
    b->k_ref[k] = pr.k_ref;
    b->c_ref_per_sqrt_m[k] = pr.c_ref_per_sqrt_m;
    b->beta[k] = pr.p.beta;
    b->mu_r[k] = pr.p.mu_r;
    b->mu_t[k] = pr.p.mu_t;
    b->cohesion_per_r_star[k] = coh;
    b->sx[k] = c.s.x();
    b->sy[k] = c.s.y();
    b->sz[k] = c.s.z();
    b->rx[k] = c.th_r.x();
    b->ry[k] = c.th_r.y();
    b->rz[k] = c.th_r.z();
    b->tt[k] = c.th_t;
  }
  detail::evaluate_pair_batch(
      *b, detail::kPairBatch, dt,
      {fl.hertz, fl.tangential, fl.rolling, fl.twisting, wall, fl.cohesion, fl.mindlin});

  Coverage cov;
  for (int k = 0; k < detail::kPairBatch; ++k) {
    const Contact& c = cs[std::size_t(k)];
    // The reference, with its inputs formed as the scalar engine formed them.
    detail::ContactInput in;
    const double dist = std::sqrt(c.d.squaredNorm());
    const double rs = c.ri + c.rj;
    if (wall) {  // as the engine's scalar wall pass formed them (a wall: lever_j 0, no spin)
      in.n = Vec3(b->dx[k], b->dy[k], b->dz[k]);
      in.overlap = c.overlap;
      in.m_red = c.m_i;
      in.r_star = c.ri;
      in.lever_i = c.ri - c.overlap;
      in.lever_j = 0.0;
      in.v_rel = c.dv + in.lever_i * c.wi.cross(in.n);
      in.w_rel = c.wi;
    } else {
      in.n = c.d * (1.0 / dist);
      in.overlap = rs - dist;
      in.m_red = 1.0 / c.inv_m_sum;
      in.r_star = c.ri * c.rj / rs;
      in.lever_i = c.ri - 0.5 * in.overlap;
      in.lever_j = c.rj - 0.5 * in.overlap;
      in.v_rel = c.dv + in.lever_i * c.wi.cross(in.n) + in.lever_j * c.wj.cross(in.n);
      in.w_rel = c.wi - c.wj;
    }
    Vec3 s = c.s, th_r = c.th_r;
    double th_t = c.th_t;
    const detail::ContactOutput ref = detail::evaluate_contact(pr, fl, in, dt, s, th_r, th_t);

    const double half = 0.5 * dt * std::abs(in.v_rel.dot(in.n));
    cov.dashpot_only += in.overlap <= 0.0;
    cov.partial += in.overlap < half;
    if (in.overlap > 0.0) {
      // A slider that slipped leaves spring and dashpot carrying exactly the limit (mu load).
      const double a = pr.p.beta * in.r_star;
      const double load =
          std::max(0.0, -ref.force_i.dot(in.n) + (fl.cohesion ? coh * in.r_star : 0.0));
      const double f_n = ref.force_i.dot(in.n);
      const Vec3 f_t = ref.force_i - f_n * in.n;
      cov.sliding += fl.tangential && load > 0.0 &&
                     std::abs(f_t.norm() - pr.p.mu_s * load) < 1e-6 * pr.p.mu_s * load;
      // the rolling and twisting torques as applied: torque_i less the friction's lever arm
      const Vec3 spin_torque = ref.torque_i - in.lever_i * in.n.cross(f_t);
      const double m_t = spin_torque.dot(in.n);
      const Vec3 m_r = spin_torque - m_t * in.n;
      cov.rolling_slip += fl.rolling && load > 0.0 &&
                          std::abs(m_r.norm() - pr.p.mu_r * a * load) < 1e-6 * pr.p.mu_r * a * load;
      cov.twisting_slip +=
          fl.twisting && load > 0.0 &&
          std::abs(std::abs(m_t) - pr.p.mu_t * a * load) < 1e-6 * pr.p.mu_t * a * load;
    }
    const Vec3 f(b->fx[k], b->fy[k], b->fz[k]);
    const Vec3 ti(b->tix[k], b->tiy[k], b->tiz[k]);
    const Vec3 tj(b->tjx[k], b->tjy[k], b->tjz[k]);
    INFO("contact " << k << " overlap " << in.overlap << " half-step reach " << half);
    CHECK(close(f, ref.force_i, 1e-9));
    CHECK(close(ti, ref.torque_i, 1e-12));
    CHECK(close(tj, ref.torque_j, 1e-12));
    CHECK(close(Vec3(b->sx[k], b->sy[k], b->sz[k]), s, 1e-12));
    CHECK(close(Vec3(b->rx[k], b->ry[k], b->rz[k]), th_r, 1e-12));
    CHECK(std::abs(b->tt[k] - th_t) <= 1e-11 * (std::abs(th_t) + 1e-12));
  }
  return cov;
}

}  // namespace

TEST_CASE(
    "pair batch: linear law with friction, rolling, twisting and cohesion equals the reference",
    "[twin][pair_batch]") {
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    const Coverage cov = compare({false, true, true, true, true}, seed);
    CHECK(cov.dashpot_only + cov.partial > 0);
  }
}

TEST_CASE(
    "pair batch: Hertz law with friction, rolling, twisting and cohesion equals the reference",
    "[twin][pair_batch]") {
  Coverage all;
  for (std::uint32_t seed = 1; seed <= 40; ++seed) {
    // odd seeds: constant k_t; even seeds: Mindlin's k_t = 8 G* a
    const Coverage cov = compare({true, true, true, true, true, seed % 2 == 0}, seed);
    all.dashpot_only += cov.dashpot_only;
    all.partial += cov.partial;
    all.sliding += cov.sliding;
    all.rolling_slip += cov.rolling_slip;
    all.twisting_slip += cov.twisting_slip;
  }
  // the random contacts reach every regime of the law
  CHECK(all.dashpot_only > 0);
  CHECK(all.partial > 0);
  CHECK(all.sliding > 0);
  CHECK(all.rolling_slip > 0);
  CHECK(all.twisting_slip > 0);
}

TEST_CASE("pair batch: each law switched off alone equals the reference", "[twin][pair_batch]") {
  const detail::ContactFlags combos[] = {
      {false, false, false, false, false},     {false, true, false, false, false},
      {true, true, false, false, false},       {false, false, true, false, false},
      {true, false, false, true, false},       {true, true, true, false, true},
      {true, true, false, false, false, true}, {true, true, true, true, true, true},
  };
  std::uint32_t seed = 100;
  for (const auto& fl : combos) compare(fl, seed++);
}

TEST_CASE("pair batch: grain-wall contacts equal the reference with the wall geometry",
          "[twin][pair_batch]") {
  Coverage all;
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    for (const int law : {0, 1, 2}) {  // linear, Hertz with constant k_t, Hertz-Mindlin
      const Coverage cov =
          compare({law > 0, true, true, true, true, law == 2}, 200 + seed, /*wall=*/true);
      all.dashpot_only += cov.dashpot_only;
      all.sliding += cov.sliding;
      all.rolling_slip += cov.rolling_slip;
    }
  }
  compare({false, false, false, false, false}, 300, true);
  compare({true, true, false, false, false}, 301, true);
  CHECK(all.dashpot_only > 0);
  CHECK(all.sliding > 0);
  CHECK(all.rolling_slip > 0);
}
