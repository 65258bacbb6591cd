// Seeded grain generator: the regolith size distribution of ICD section 5 (diameters 1 to 10 mm,
// number density ~ d^-3, grain density 3000 kg/m^3) placed as a granular gas (non-overlapping,
// isotropic Gaussian velocities), as in the paper's Fig. 2 (1 cm/s dispersion at start).
// A settled bed is made from such a gas by settling it in the engine (see twin_products.md).
//
// Fidelity knobs (docs/twin_fidelity.md), applied to the physical sample in this order:
//   keep_diameter_min_m  grains below this diameter are not simulated; their mass goes to more
//                        grains drawn from the kept range (total mass conserved)
//   coarse_grain_factor  every diameter is multiplied by s >= 1 and the count divided by s^3
//                        (total mass conserved; the coarse-graining of Bierwisch et al. 2009,
//                        J. Mech. Phys. Solids 57, 10)
//   grain_count          if > 0, the number of grains simulated, overriding the mass target
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "aosat/twin/grain_sample.hpp"

namespace aosat::twin {

class GeneratorError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SizeDistribution {
  double diameter_min_m = 0.001;
  double diameter_max_m = 0.010;
  double exponent = -3.0;  // dN/dd ~ d^exponent
  // Number-weighted cumulative distribution F(d) on [min, max].
  double cdf(double d_m) const;
  // Inverse of cdf: the diameter for a uniform u in [0, 1].
  double quantile(double u) const;
  // Mean of d^3 (m^3), for mass bookkeeping.
  double mean_cube_m3() const;
};

struct FidelityKnobs {
  double keep_diameter_min_m = 0.0;  // 0: keep all
  double coarse_grain_factor = 1.0;  // >= 1
  std::int64_t grain_count = 0;      // 0: from the mass target
};

struct GasDef {
  SizeDistribution sizes;
  double density_kg_m3 = 3000.0;
  int material = 0;
  // Physical amount of regolith: either a grain count of the full distribution, or a mass.
  std::int64_t physical_grain_count = 100'000;  // the paper's Fig. 2 scene
  double physical_mass_kg = 0.0;                // > 0 overrides physical_grain_count
  FidelityKnobs fidelity;
  Eigen::Vector3d region_lo_B_m{-0.10, -0.10, -0.16};  // grains lie wholly inside the region
  Eigen::Vector3d region_hi_B_m{0.10, 0.10, 0.04};
  // RMS speed of the grains (3-D), Gaussian per component with sigma = v_rms / sqrt(3), net
  // momentum removed.
  double velocity_rms_m_s = 0.01;
  std::uint64_t seed = 1;
  int max_attempts_per_grain = 20000;
};

// What the knobs made of the physical sample: counts and masses before and after.
struct GeneratorReport {
  std::int64_t physical_count = 0;
  double physical_mass_kg = 0;
  std::int64_t simulated_count = 0;
  double simulated_mass_kg = 0;
  double solid_fraction = 0;  // simulated solid volume / region volume
  SizeDistribution simulated_sizes;
};

// Throws GeneratorError naming the parameter and the bound it broke (or when the region is too
// full for random sequential insertion, about 0.3 solid fraction for this distribution).
GrainSample generate_gas(const GasDef& def, GeneratorReport* report = nullptr);

// Splitmix64-seeded xoshiro256** generator: fixed algorithm, so samples are identical on every
// platform and standard library (std::normal_distribution is not specified bit for bit).
class Rng {
 public:
  explicit Rng(std::uint64_t seed);
  std::uint64_t next();
  double uniform();  // [0, 1)
  double normal();   // standard normal (Box-Muller)

 private:
  std::uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0;
};

}  // namespace aosat::twin

// ---- settled beds (needs the engine) --------------------------------------------------------
#include "aosat/twin/engine.hpp"

namespace aosat::twin {

// A bed is settled when the mean grain speed stays below speed_factor * sqrt(g d_mean) for
// hold_s (no creep), g the field at the floor centre (|omega x (omega x r)|), d_mean the mean
// diameter. Checked every check_every_s of simulated time.
// Rattlers and the last grains to find a seat keep the mean low while they still move, so the
// fastest grain must also be below max_speed_factor * sqrt(g d_mean).
struct SettleCriteria {
  double speed_factor = 1e-3;
  double max_speed_factor = 1e-2;
  double hold_s = 2.0;
  double max_time_s = 600.0;
  double check_every_s = 0.2;
  // A hold passes only if no grain moved more than this many mean diameters during it (slow
  // creep under the speed threshold restarts the hold).
  double max_creep_factor = 1e-3;
};

struct SettleReport {
  bool settled = false;
  double settled_at_s = 0;    // start of the hold that passed
  double mean_speed_m_s = 0;  // at the end
  double max_speed_m_s = 0;   // at the end
  double threshold_m_s = 0;
  double field_m_s2 = 0;        // at the floor centre
  double max_creep_m = 0;       // largest grain displacement during the hold
  double bed_height_m = 0;      // median column top above the floor
  double packing_fraction = 0;  // solid volume / (floor area x bed height)
};

// Steps the engine until settled or max_time_s; box = the closed box of the grains (the floor is
// box_lo.z, +Z up: the ICD chamber with the spin about +X puts the floor farthest from the axis).
SettleReport settle_bed(Engine& engine, const Eigen::Vector3d& box_lo_B_m,
                        const Eigen::Vector3d& box_hi_B_m, const SettleCriteria& criteria = {});
// Bed height and packing fraction of the engine's grains at the current state.
void measure_bed(const Engine& engine, const Eigen::Vector3d& box_lo_B_m,
                 const Eigen::Vector3d& box_hi_B_m, double& bed_height_m, double& packing_fraction);
double mean_speed_m_s(const Engine& engine);

}  // namespace aosat::twin
