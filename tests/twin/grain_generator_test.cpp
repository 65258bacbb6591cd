// Grain generator (twin/src/grain_generator.cpp): the d^-3 law (analytic moments, a
// Kolmogorov-Smirnov check on the sample), non-overlap, velocity dispersion, seeding and the
// mass-conserving fidelity knobs.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>

#include "aosat/twin/grain_generator.hpp"

using namespace aosat::twin;

TEST_CASE("size distribution: cdf and quantile of d^-3 on [1, 10] mm are analytic inverses") {
  SizeDistribution s;
  // F(d) = (1/d0^2 - 1/d^2) / (1/d0^2 - 1/d1^2): F(2 mm) = (1 - 1/4) / (1 - 1/100) = 0.7576
  CHECK(s.cdf(0.002) == Approx(0.75 / 0.99).epsilon(1e-12));
  for (double u : {0.0, 0.1, 0.5, 0.9, 0.999})
    CHECK(s.cdf(s.quantile(u)) == Approx(u).margin(1e-12));
  // <d^3> = (d1 - d0) / ((1/d0^2 - 1/d1^2) / 2) = 9e-3 / (0.5 * 0.99e6) = 1.818e-8 m^3
  CHECK(s.mean_cube_m3() == Approx(9e-3 / (0.5 * 0.99e6)).epsilon(1e-12));
}

TEST_CASE("gas: diameters follow d^-3 (Kolmogorov-Smirnov) and no two grains overlap") {
  GasDef def;
  def.fidelity.grain_count = 4000;
  def.seed = 42;
  GeneratorReport rep;
  auto g = generate_gas(def, &rep);
  REQUIRE(g.size() == 4000);
  std::vector<double> d;
  for (double r : g.radius_m) d.push_back(2 * r);
  std::sort(d.begin(), d.end());
  double ks = 0;
  const double n = double(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) {
    const double F = def.sizes.cdf(d[i]);
    ks = std::max({ks, std::abs(F - i / n), std::abs(F - (i + 1) / n)});
  }
  // 1.36 / sqrt(n) is the 5 % critical value of the one-sample KS statistic.
  INFO("KS D = " << ks << ", critical " << 1.36 / std::sqrt(n));
  CHECK(ks < 1.36 / std::sqrt(n));
  CHECK(d.front() >= 0.001);
  CHECK(d.back() <= 0.010);

  // Non-overlap (all pairs) and containment.
  for (std::size_t i = 0; i < g.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      CHECK_FALSE(g.position_B_m[i][a] - g.radius_m[i] < def.region_lo_B_m[a]);
      CHECK_FALSE(g.position_B_m[i][a] + g.radius_m[i] > def.region_hi_B_m[a]);
    }
    for (std::size_t j = i + 1; j < g.size(); ++j) {
      const double rr = g.radius_m[i] + g.radius_m[j];
      if ((g.position_B_m[i] - g.position_B_m[j]).squaredNorm() < rr * rr)
        FAIL("overlap " << i << " " << j);
    }
  }
  CHECK(rep.solid_fraction == Approx(g.solid_volume_m3() / 8e-3).epsilon(1e-12));
}

TEST_CASE("gas: velocities have the requested RMS and zero net momentum") {
  GasDef def;
  def.fidelity.grain_count = 2000;
  def.velocity_rms_m_s = 0.01;  // the paper's Fig. 2: 1 cm/s dispersion
  auto g = generate_gas(def);
  double v2 = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  double m = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    v2 += g.velocity_B_m_s[i].squaredNorm();
    p += g.mass_kg(i) * g.velocity_B_m_s[i];
    m += g.mass_kg(i);
  }
  CHECK(std::sqrt(v2 / g.size()) == Approx(0.01).epsilon(1e-12));
  CHECK((p / m).norm() < 1e-15);
}

TEST_CASE("gas: the same seed gives the same sample bit for bit, another seed does not") {
  GasDef def;
  def.fidelity.grain_count = 500;
  auto a = generate_gas(def);
  auto b = generate_gas(def);
  def.seed = 2;
  auto c = generate_gas(def);
  CHECK(a.position_B_m == b.position_B_m);
  CHECK(a.velocity_B_m_s == b.velocity_B_m_s);
  CHECK(a.radius_m == b.radius_m);
  CHECK_FALSE(a.position_B_m == c.position_B_m);
}

TEST_CASE("fidelity knobs: size cut and coarse-graining conserve mass, count scales as s^-3") {
  GasDef def;
  def.physical_grain_count = 100'000;  // the paper's Fig. 2 scene
  GeneratorReport full;
  def.fidelity.grain_count = 1;  // only the bookkeeping is wanted here: place one grain
  generate_gas(def, &full);
  // physical mass = N rho pi/6 <d^3> = 1e5 * 3000 * pi/6 * 1.818e-8 = 2.856 kg
  CHECK(full.physical_mass_kg == Approx(1e5 * 3000 * std::numbers::pi / 6 * 9e-3 / (0.5 * 0.99e6)));

  def.fidelity.grain_count = 0;
  def.fidelity.keep_diameter_min_m = 0.002;
  def.fidelity.coarse_grain_factor = 1.5;
  GeneratorReport rep;
  auto g = generate_gas(def, &rep);
  SizeDistribution kept = def.sizes;
  kept.diameter_min_m = 0.002;
  const double expected_n = full.physical_mass_kg /
                            (3000 * std::numbers::pi / 6 * kept.mean_cube_m3()) / (1.5 * 1.5 * 1.5);
  CHECK(double(rep.simulated_count) == Approx(expected_n).margin(0.5));
  CHECK(rep.simulated_sizes.diameter_min_m == Approx(0.003));
  CHECK(rep.simulated_sizes.diameter_max_m == Approx(0.015));
  // The sample's mass is the physical mass up to sampling noise (a few hundred grains of d^-3).
  CHECK(rep.simulated_mass_kg == Approx(full.physical_mass_kg).epsilon(0.15));
}

TEST_CASE("generator: bad parameters name the parameter and the bound") {
  GasDef def;
  def.fidelity.grain_count = 10;
  def.fidelity.coarse_grain_factor = 0.5;
  CHECK_THROWS_WITH(generate_gas(def),
                    Catch::Contains("coarse_grain_factor") && Catch::Contains(">= 1"));
  def.fidelity.coarse_grain_factor = 1;
  def.sizes.diameter_max_m = 0.0005;
  CHECK_THROWS_WITH(generate_gas(def), Catch::Contains("diameter_max_m"));
  def = GasDef{};
  def.fidelity.grain_count = 2'000'000;  // far too full
  CHECK_THROWS_WITH(generate_gas(def), Catch::Contains("solid fraction"));
}
