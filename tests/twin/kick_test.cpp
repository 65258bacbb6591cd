// The leapfrog's kick-drift pass (twin/src/kick.hpp, private to the engine): without spin it runs
// on the flat component arrays (four grains as three AVX2 vectors where the CPU has AVX2), with
// spin one grain per vector lane. The flat path must give the per-grain path's bits for every
// grain (the engine's reruns and thread counts rely on one arithmetic), whatever the run of
// active grains it falls in, and both must give the kick-drift-kick of docs/twin_physics.md.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "kick.hpp"

using namespace aosat::twin::detail;

namespace {

// Random grain arrays for n grains; with_frozen: every 13th grain and every 11th from the 5th
// frozen (state 1), so the active grains come in runs of several lengths.
struct Grains {
  std::size_t n;
  std::vector<double> x, v, w, vp, wp, sp, f, tau, x_ref, inv_m, inv_i;
  std::vector<std::uint8_t> state;
  Grains(std::size_t n_in, std::uint32_t seed, bool with_frozen)
      : n(n_in),
        x(3 * n),
        v(3 * n),
        w(3 * n),
        vp(3 * n, 0.0),
        wp(3 * n, 0.0),
        sp(n, 0.0),
        f(3 * n),
        tau(3 * n),
        x_ref(3 * n),
        inv_m(n),
        inv_i(n),
        state(n, 0) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (std::size_t e = 0; e < 3 * n; ++e) {
      x[e] = 0.05 * u(rng);
      v[e] = 1e-2 * u(rng);
      w[e] = u(rng);
      f[e] = 1e-5 * u(rng);
      tau[e] = 1e-9 * u(rng);
      // Most grains near their reference position, some beyond half the skin.
      x_ref[e] = x[e] + (e % 17 == 0 ? 1e-4 : 1e-7) * u(rng);
    }
    for (std::size_t i = 0; i < n; ++i) {
      inv_m[i] = 1e5 * (1.0 + 0.5 * u(rng));
      inv_i[i] = 1e11 * (1.0 + 0.5 * u(rng));
      if (with_frozen && (i % 11 == 5 || i % 13 == 0)) state[i] = 1;
    }
  }
  KickArrays arrays() {
    return {x.data(), v.data(),   w.data(),     vp.data(),    wp.data(),    sp.data(),
            f.data(), tau.data(), x_ref.data(), inv_m.data(), inv_i.data(), state.data()};
  }
};

KickConstants constants(bool uniform, bool close, bool open, double lim2) {
  KickConstants k{};
  k.g[0] = uniform ? 3e-4 : 0.0;  // three different components: the flat path spreads them
  k.g[1] = uniform ? 1e-3 : 0.0;
  k.g[2] = uniform ? -2e-2 : 0.0;
  k.h = 0.5 * 2e-5;
  k.lim2 = lim2;
  k.spinning = false;
  k.uniform = uniform;
  k.close = close;
  k.open = open;
  return k;
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

}  // namespace

TEST_CASE("kick without spin gives the per-grain bits on every grain, any run of active grains",
          "[twin][kick]") {
  for (const bool uniform : {true, false})
    for (const bool with_frozen : {false, true})
      for (const int phase : {0, 1, 2})  // close and open, close only, open only
        for (const std::size_t n :
             {std::size_t(1), std::size_t(7), std::size_t(64), std::size_t(203)}) {
          const bool close = phase != 2, open = phase != 1;
          const KickConstants k = constants(uniform, close, open, 0.25 * 1e-8);
          Grains flat(n, std::uint32_t(n * 7 + phase), with_frozen);
          Grains ref(n, std::uint32_t(n * 7 + phase), with_frozen);
          // An odd start too: the flat path's groups of four then fall differently.
          const std::size_t i0 = n > 3 ? 3 : 0;
          const int moved_flat = kick_grains(flat.arrays(), k, i0, n);
          const int moved_ref = kick_grains_per_grain(ref.arrays(), k, i0, n);
          CAPTURE(uniform, with_frozen, phase, n);
          CHECK(moved_flat == moved_ref);
          CHECK(same_bits(flat.x, ref.x));
          CHECK(same_bits(flat.v, ref.v));
          CHECK(same_bits(flat.w, ref.w));
          CHECK(same_bits(flat.vp, ref.vp));
          CHECK(same_bits(flat.wp, ref.wp));
          CHECK(same_bits(flat.sp, ref.sp));
        }
}

TEST_CASE("kick without spin is the leapfrog's half kicks and drift, grain by grain",
          "[twin][kick]") {
  const std::size_t n = 41;
  Grains g(n, 12345, false);
  const Grains before = g;
  // Half the skin: 1e-5 m, so the grains displaced by up to 1e-4 m from x_ref trip the check.
  const double half_skin = 1e-5;
  const KickConstants k = constants(true, true, true, half_skin * half_skin);
  const int moved = kick_grains(g.arrays(), k, 0, n);
  const double h = k.h;
  bool any_out = false;
  for (std::size_t i = 0; i < n; ++i) {
    double d2 = 0.0, p2 = 0.0;
    for (int c = 0; c < 3; ++c) {
      const std::size_t e = 3 * i + std::size_t(c);
      const double a = before.f[e] * before.inv_m[i] + k.g[c];
      const double alpha = before.tau[e] * before.inv_i[i];
      const double v_full = before.v[e] + h * a;  // closing half kick: v(t)
      const double v_half = v_full + h * a;       // opening half kick: v(t + dt/2)
      CHECK(g.v[e] == Approx(v_half).epsilon(1e-14));
      CHECK(g.x[e] == Approx(before.x[e] + 2.0 * h * v_half).epsilon(1e-14));
      // Predicted at the next force time: v(t + dt) ~ v_half + h a
      CHECK(g.vp[e] == Approx(2.0 * v_half - v_full).epsilon(1e-12));
      CHECK(g.w[e] == Approx(before.w[e] + 2.0 * h * alpha).epsilon(1e-14));
      const double d = g.x[e] - before.x_ref[e];
      d2 += d * d;
      p2 += g.vp[e] * g.vp[e];
    }
    CHECK(g.sp[i] == Approx(std::sqrt(p2)).epsilon(1e-14));
    any_out = any_out || d2 > half_skin * half_skin;
  }
  REQUIRE(any_out);  // the set-up displaces some grains beyond half the skin
  CHECK(moved == 1);
  // None beyond it: no rebuild asked for.
  Grains still(n, 12345, false);
  for (std::size_t e = 0; e < 3 * n; ++e) still.x_ref[e] = still.x[e];
  CHECK(kick_grains(still.arrays(), constants(true, true, true, 1.0), 0, n) == 0);
}
