// Settled bed (twin/src/grain_generator.cpp settle_bed, on the engine): a few hundred grains with
// softened contacts, poured in a 4 x 4 cm box at the chamber floor and settled at 0.25 RPM, come
// to rest (mean speed < 1e-3 sqrt(g d) and no creep), the contact forces sum to zero to
// round-off (Newton's third law, walls included) and balance the centrifugal load; the packing
// fraction is printed.
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <iostream>

#include "aosat/twin/grain_generator.hpp"
#include "aosat/twin/scene_config.hpp"

using namespace aosat::twin;

namespace {
const char* kScene = R"([scene]
name = "settled_bed_test"
threads = 1
[[material]]
name = "regolith"
e_n = 0.3
e_t = 0.5
mu_s = 0.6
mu_r = 0.2
mu_t = 0.1
[contact]
law = "linear"
k_n_n_per_m = 0.1   # softened: 10 mm grains landing at 2 mm/s overlap 4 % of R
dt_factor = 20.0
[walls]
box_min_m = [-0.02, -0.02, -0.16]
box_max_m = [0.02, 0.02, -0.08]
[spin]
rpm = 0.25
[grains]
source = "gas"
velocity_rms_m_s = 0.0
seed = 11
region_min_m = [-0.02, -0.02, -0.16]
region_max_m = [0.02, 0.02, -0.11]
[fidelity]
keep_diameter_min_m = 0.003
grain_count = 300
)";
}  // namespace

TEST_CASE("settled bed at 0.25 RPM comes to rest, forces balance, packing fraction reported") {
  const Scene scene = parse_scene(kScene, "settled_bed_test.toml");
  const GrainSample grains = build_grains(scene);
  Engine e = build_engine(scene, grains);
  SettleCriteria c;
  c.speed_factor = 1e-3;
  c.hold_s = 5.0;
  c.max_time_s = 400.0;
  c.check_every_s = 0.5;
  const SettleReport rep = settle_bed(e, scene.box_min_B_m, scene.box_max_B_m, c);
  std::cout << "settled bed: " << e.grain_count() << " grains, settled after " << rep.settled_at_s
            << " s, field " << rep.field_m_s2 << " m/s^2, mean speed " << rep.mean_speed_m_s
            << " m/s (threshold " << rep.threshold_m_s << "), max speed " << rep.max_speed_m_s
            << " m/s, creep " << rep.max_creep_m << " m, bed height " << rep.bed_height_m
            << " m, packing fraction " << rep.packing_fraction << " (" << e.step_count()
            << " steps)\n";
  CHECK(rep.field_m_s2 == Approx(1.1e-4).epsilon(0.02));  // ICD 5: about 1.1e-4 m/s^2 at 0.25 RPM
  REQUIRE(rep.settled);
  CHECK(rep.mean_speed_m_s < rep.threshold_m_s);
  double d_mean = 0;
  for (double r : e.radii_m()) d_mean += 2 * r / double(e.grain_count());
  CHECK(rep.max_creep_m < 1e-3 * d_mean);  // no creep during the hold
  // ... nor after it: 20 s more, every grain stays within 1e-3 d of its seat, speeds stay low.
  const auto seated = e.positions_B();
  e.step(static_cast<std::uint64_t>(std::llround(20.0 / e.dt_s())));
  double creep = 0;
  for (std::size_t i = 0; i < seated.size(); ++i)
    creep = std::max(creep, (e.positions_B()[i] - seated[i]).norm());
  std::cout << "settled bed: largest displacement over 20 s more: " << creep << " m\n";
  CHECK(creep < 1e-3 * d_mean);
  CHECK(mean_speed_m_s(e) < rep.threshold_m_s);
  CHECK(rep.packing_fraction > 0.35);
  CHECK(rep.packing_fraction < 0.70);

  // Newton's third law: grain-grain forces cancel; what is left is minus the force on the walls.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double scale = 0;
  for (const auto& f : e.contact_forces_B()) {
    sum += f;
    scale += f.norm();
  }
  for (const auto& f : e.plane_forces_B()) sum += f;
  INFO("residual " << sum.transpose() << " N of " << scale << " N total");
  CHECK(sum.norm() < 1e-12 * scale);

  // At rest the contacts carry the centrifugal load: sum F_contact = sum m omega x (omega x r).
  const Eigen::Vector3d w = e.spin_at(e.time_s()).omega_BN_B_rad_s;
  Eigen::Vector3d load = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < e.grain_count(); ++i)
    load += e.masses_kg()[i] * w.cross(w.cross(e.positions_B()[i]));
  Eigen::Vector3d contact = Eigen::Vector3d::Zero();
  for (const auto& f : e.contact_forces_B()) contact += f;
  INFO("contact " << contact.transpose() << " vs load " << load.transpose());
  CHECK((contact - load).norm() < 1e-3 * load.norm());
}
