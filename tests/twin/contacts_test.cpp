// Engine::contacts / contact_counts (twin/src/contacts.cpp): the contacts of the last step against
// statics (a grain resting on the floor carries m g; a stack of two carries m g between them and
// 2 m g on the floor, linear and Hertz laws), and against the engine's own per-grain force sums
// on a lattice bed split over two threads.
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>

#include "aosat/twin/contact_kernels.hpp"
#include "aosat/twin/engine.hpp"

using namespace aosat::twin;

namespace {

constexpr double kG = 9.81;  // m/s^2, a ground test: uniform field along -z

EngineDef floor_def(NormalLaw law) {
  EngineDef def;
  def.materials[0].e_n = 0.3;  // strongly damped: the grains come to rest in a few periods
  def.contact.law = law;
  def.contact.k_n_n_per_m = 1000.0;
  def.uniform_acceleration_B_m_s2 = Eigen::Vector3d(0, 0, -kG);
  def.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 1}, 0});
  return def;
}

// Steps for about n_periods contact times.
void settle(Engine& e, double n_periods) {
  e.step(std::uint64_t(std::ceil(n_periods * e.contact_time_s() / e.dt_s())));
}

}  // namespace

TEST_CASE("contacts: none before the first step, then the engine's own", "[twin][contacts]") {
  Engine e(floor_def(NormalLaw::linear));
  e.add_grain({{0, 0, 0.001}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
  CHECK_FALSE(e.has_contacts());
  CHECK_THROWS_AS(e.contacts(), std::logic_error);
  e.step();
  CHECK(e.has_contacts());
  e.add_grain({{0.01, 0, 0.001}, {0, 0, 0}, {0, 0, 0}, 0.001, 0});
  CHECK_FALSE(e.has_contacts());  // the new grain has no forces yet
}

TEST_CASE("contacts: a grain resting on the floor carries m g (linear law)", "[twin][contacts]") {
  Engine e(floor_def(NormalLaw::linear));
  const double r = 0.001;
  e.add_grain({{0, 0, r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  settle(e, 60.0);
  const double mg = e.masses_kg()[0] * kG;
  const auto counts = e.contact_counts();
  CHECK(counts.grain_grain == 0);
  CHECK(counts.grain_wall == 1);
  const auto c = e.contacts();
  REQUIRE(c.size() == 1);
  CHECK(c[0].i == 0);
  CHECK(c[0].wall == 0);
  CHECK(c[0].normal_B == Eigen::Vector3d(0, 0, -1));  // towards the floor
  // The floor pushes up with m g; the spring holds it at overlap m g / k.
  CHECK(c[0].force_normal_B_n.z() == Approx(mg).epsilon(1e-6));
  CHECK(std::abs(c[0].force_normal_B_n.x()) + std::abs(c[0].force_normal_B_n.y()) == 0.0);
  CHECK(c[0].force_tangential_B_n.norm() < 1e-12 * mg);
  CHECK(c[0].overlap_m == Approx(mg / 1000.0).epsilon(1e-6));
  // The same force the engine applied to the grain.
  CHECK((c[0].force_normal_B_n + c[0].force_tangential_B_n - e.contact_forces_B()[0]).norm() <=
        1e-15 * mg);
}

TEST_CASE("contacts: a grain resting on the floor carries m g (Hertz law)", "[twin][contacts]") {
  EngineDef def = floor_def(NormalLaw::hertz);
  def.contact.hertz_reference_speed_m_s = 0.01;
  Engine e(def);
  const double r = 0.001;
  e.add_grain({{0, 0, r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  settle(e, 60.0);
  const double mg = e.masses_kg()[0] * kG;
  const auto c = e.contacts();
  REQUIRE(c.size() == 1);
  CHECK(c[0].force_normal_B_n.z() == Approx(mg).epsilon(1e-6));
  // f = k_h overlap^(3/2), k_h = 4/3 E* sqrt(R), R = r against a flat wall.
  const MaterialDef& m = def.materials[0];
  const double e_star = kernels::hertz_effective_modulus_pa(m.youngs_modulus_pa, m.poisson_ratio,
                                                            m.youngs_modulus_pa, m.poisson_ratio);
  const double k_h = kernels::hertz_stiffness(e_star, r);
  CHECK(c[0].overlap_m == Approx(std::pow(mg / k_h, 2.0 / 3.0)).epsilon(1e-6));
}

TEST_CASE("contacts: a stack of two grains, m g between them and 2 m g on the floor",
          "[twin][contacts]") {
  Engine e(floor_def(NormalLaw::linear));
  const double r = 0.001;
  e.add_grain({{0, 0, r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  e.add_grain({{0, 0, 3 * r}, {0, 0, 0}, {0, 0, 0}, r, 0});
  settle(e, 100.0);
  const double mg = e.masses_kg()[0] * kG;
  const auto counts = e.contact_counts();
  CHECK(counts.grain_grain == 1);
  CHECK(counts.grain_wall == 1);
  const auto c = e.contacts();
  REQUIRE(c.size() == 2);
  // Sorted by i, then grains before walls: (0, 1), then (0, floor).
  CHECK(c[0].i == 0);
  CHECK(c[0].j == 1);
  CHECK(c[0].wall == -1);
  CHECK(c[0].normal_B.z() == Approx(1.0).epsilon(1e-15));         // from 0 up to 1
  CHECK(c[0].force_normal_B_n.z() == Approx(-mg).epsilon(1e-6));  // the top grain presses down
  CHECK(c[0].overlap_m == Approx(mg / 1000.0).epsilon(1e-6));     // series springs of equal k
  CHECK(c[1].i == 0);
  CHECK(c[1].wall == 0);
  CHECK(c[1].force_normal_B_n.z() == Approx(2.0 * mg).epsilon(1e-6));
  CHECK(c[1].overlap_m == Approx(2.0 * mg / 1000.0).epsilon(1e-6));
}

TEST_CASE("contacts: a sheared lattice bed on two threads: each grain's contacts sum to its force",
          "[twin][contacts]") {
  // 14^3 = 2744 grains (above the engine's parallel threshold, so two threads share the pairs),
  // on a cubic lattice 1 % closer than touching, on a floor they overlap too, moving at random:
  // friction builds tangential springs. Every overlap is 1 or 2 % of the radius and every other gap
  // is ~0.8 r, so no pair is within the half-step dashpot reach without overlapping: the listed
  // contacts are all the forces the grains feel (no field).
  EngineDef def;
  def.materials[0].e_n = 0.5;
  def.materials[0].mu_s = 0.5;
  def.contact.k_n_n_per_m = 1000.0;
  def.planes.push_back(PlaneWallDef{"floor", {0, 0, 0}, {0, 0, 1}, 0});
  const double r = 0.001, a = 2.0 * r * 0.99;
  const int n = 14;
  std::vector<GrainDef> grains;
  std::uint64_t seed = 12345;
  auto uniform = [&] {  // splitmix64, in [-1, 1)
    seed += 0x9E3779B97F4A7C15ull;
    std::uint64_t z = seed;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return double((z ^ (z >> 31)) >> 11) * 0x1.0p-52 - 1.0;
  };
  for (int ix = 0; ix < n; ++ix)
    for (int iy = 0; iy < n; ++iy)
      for (int iz = 0; iz < n; ++iz)
        grains.push_back({{ix * a, iy * a, 0.99 * r + iz * a},
                          {1e-3 * uniform(), 1e-3 * uniform(), 1e-3 * uniform()},
                          {0.1 * uniform(), 0.1 * uniform(), 0.1 * uniform()},
                          r,
                          0});
  def.threads = 2;
  Engine two(def);
  two.add_grains(grains);
  two.step(5);
  const auto counts = two.contact_counts();
  CHECK(counts.grain_grain == std::size_t(3 * (n - 1) * n * n));
  CHECK(counts.grain_wall == std::size_t(n * n));
  const auto c = two.contacts();
  REQUIRE(c.size() == counts.grain_grain + counts.grain_wall);
  std::vector<Eigen::Vector3d> sum(grains.size(), Eigen::Vector3d::Zero());
  double f_scale = 0.0, ft_max = 0.0;
  for (const ContactRecord& k : c) {
    const Eigen::Vector3d f = k.force_normal_B_n + k.force_tangential_B_n;
    sum[k.i] += f;
    if (k.wall < 0) sum[k.j] -= f;
    f_scale = std::max(f_scale, f.norm());
    ft_max = std::max(ft_max, k.force_tangential_B_n.norm());
    // The split: normal part along the normal, tangential part across it.
    CHECK(k.force_normal_B_n.cross(k.normal_B).norm() <= 1e-12 * f.norm());
    CHECK(std::abs(k.force_tangential_B_n.dot(k.normal_B)) <= 1e-12 * f.norm());
    // Lattice neighbours overlap by 2 % of r, the bottom layer the floor by 1 %.
    CHECK(k.overlap_m == Approx(k.wall < 0 ? 0.02 * r : 0.01 * r).epsilon(0.05));
  }
  CHECK(ft_max > 1e-3 * f_scale);  // friction is at work
  double worst = 0.0;
  for (std::size_t g = 0; g < grains.size(); ++g)
    worst = std::max(worst, (sum[g] - two.contact_forces_B()[g]).norm());
  CHECK(worst <= 1e-12 * f_scale);
  // One thread: the same contacts, bit for bit.
  def.threads = 1;
  Engine one(def);
  one.add_grains(grains);
  one.step(5);
  const auto c1 = one.contacts();
  REQUIRE(c1.size() == c.size());
  bool same = true;
  for (std::size_t k = 0; k < c.size(); ++k)
    same = same && c[k].i == c1[k].i && c[k].j == c1[k].j && c[k].wall == c1[k].wall &&
           c[k].force_normal_B_n == c1[k].force_normal_B_n &&
           c[k].force_tangential_B_n == c1[k].force_tangential_B_n;
  CHECK(same);
}
