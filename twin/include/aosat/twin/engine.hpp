// The soft-sphere DEM engine of the twin: grains in the spinning chamber (body frame B, a
// rotating frame: centrifugal, Coriolis and Euler terms from the spin-state series; no
// self-gravity), contacts with history (normal, tangential, rolling, twisting, cohesion), plane
// walls, the penetrometer plate, vibrator patches, taxels, bead injection and the gas-jet
// forcing. Integration: kick-drift-kick leapfrog in double precision (PKDGRAV's scheme, paper
// sec. 5) with the Coriolis term applied as an exact rotation of the velocity.
// Physics and sources: docs/twin_physics.md. Threading: OpenMP; forces are accumulated per grain
// in a fixed order, so results are bit-identical for any thread count.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "aosat/twin/defs.hpp"
#include "aosat/twin/spin_state.hpp"

namespace aosat::twin {

using GrainIndex = std::uint32_t;

struct GrainDef {
  Eigen::Vector3d position_B = Eigen::Vector3d::Zero();  // m
  Eigen::Vector3d velocity_B = Eigen::Vector3d::Zero();  // m/s, relative to the chamber
  Eigen::Vector3d omega_B = Eigen::Vector3d::Zero();     // rad/s, relative to the chamber
  double radius_m = 0.001;
  MaterialId material = 0;
  double density_kg_m3 = 0.0;  // 0 = the material's density
};

// sleeping: at rest in B and not integrated until something wakes it (EngineDef::sleep); it
// still pushes back with its own mass and feels walls, the plate and awake grains.
enum class GrainState : std::uint8_t { active = 0, frozen = 1, removed = 2, sleeping = 3 };

// Force exerted by the grains on one taxel: normal (compression > 0) and the shear components
// along the taxel's shear1_B and shear2_B.
struct TaxelForce {
  double fn_n = 0.0;
  double fs1_n = 0.0;
  double fs2_n = 0.0;
};

// Energy terms in the rotating frame (J). For a constant spin and no dissipation,
// total = kinetic + rotational + centrifugal + springs is conserved (the Jacobi integral).
struct EnergyTerms {
  double kinetic_translational_j = 0.0;  // sum m v_B^2 / 2
  double kinetic_rotational_j = 0.0;     // sum I omega_B^2 / 2 (spin relative to the chamber)
  double centrifugal_potential_j = 0.0;  // -sum m |omega x r|^2 / 2
  double uniform_potential_j = 0.0;      // -sum m g . r (EngineDef::uniform_acceleration_B_m_s2)
  double spring_normal_j = 0.0;          // elastic normal energy of every contact
  double spring_tangential_j = 0.0;      // tangential, rolling and twisting springs
  double total_j() const {
    return kinetic_translational_j + kinetic_rotational_j + centrifugal_potential_j +
           uniform_potential_j + spring_normal_j + spring_tangential_j;
  }
};

// Mixed parameters of one material pair (after PairOverride), as used by the kernels.
struct PairParameters {
  double e_n = 0, e_t = 0, mu_s = 0, mu_r = 0, mu_t = 0, beta = 0, surface_energy_j_m2 = 0;
  double k_n_n_per_m = 0;  // linear law (after stiffness_scale)
  double e_star_pa = 0;    // Hertz law effective modulus (after stiffness_scale)
  double g_star_pa = 0;    // Mindlin effective shear modulus (after stiffness_scale)
  double hertz_alpha = 0;  // Hertz damping factor for e_n
};

struct EngineStats {
  std::uint64_t neighbour_rebuilds = 0;
  std::size_t candidate_pairs = 0;  // pairs in the Verlet list
  std::size_t touching_pairs = 0;   // grain-grain contacts at the last step
  std::size_t wall_contacts = 0;    // grain-wall contacts at the last step
  // Wall-clock seconds spent in each phase since the engine was made (where a run's time goes).
  double kick_drift_s = 0.0;  // half kicks, drift, skin check
  double pair_s = 0.0;        // grain-grain forces
  double wall_s = 0.0;        // walls, plate, gas jets and their sums
  double neighbour_s = 0.0;   // neighbour-list and wall-candidate rebuilds
  // Grains integrated (kicked and drifted), summed over the steps since the engine was made or
  // restored: grains x steps without sleeping or an active region.
  std::uint64_t integrated_grain_steps = 0;
  std::size_t sleeping_grains = 0;  // now (EngineDef::sleep)
  std::uint64_t sleep_events = 0;   // grains that fell asleep, since made or restored
  std::uint64_t wake_events = 0;    // grains that woke
};

// One contact of the last force pass (Engine::contacts): grain i against grain j or a wall.
// Forces are those on i (on j or the wall: the opposite), split along the contact normal
// (spring, dashpot and cohesion) and across it (tangential spring-dashpot-slider).
struct ContactRecord {
  GrainIndex i = 0;
  GrainIndex j = 0;        // the other grain (i < j) when wall < 0
  std::int32_t wall = -1;  // -1: grain-grain; else the plane (EngineDef::planes index), or
                           // planes.size() for the penetrometer plate
  double overlap_m = 0.0;  // > 0
  Eigen::Vector3d normal_B = Eigen::Vector3d::Zero();          // unit, from i towards j or the wall
  Eigen::Vector3d force_normal_B_n = Eigen::Vector3d::Zero();  // on i, along normal_B
  Eigen::Vector3d force_tangential_B_n = Eigen::Vector3d::Zero();  // on i, normal to it
};

struct ContactCounts {
  std::size_t grain_grain = 0;
  std::size_t grain_wall = 0;  // planes and the plate
};

class Engine {
 public:
  // Validates def (DefError on a bad value). The time step is fixed when the first step runs
  // (or now, if def.min_radius_m and def.max_radius_m are given).
  explicit Engine(EngineDef def);
  ~Engine();
  Engine(Engine&&) noexcept;
  Engine& operator=(Engine&&) noexcept;
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  // Adds a grain now; returns its index (stable for the engine's life). A grain whose contacts
  // would need a time step below the fixed one throws DefError.
  GrainIndex add_grain(const GrainDef& grain);
  void add_grains(std::span<const GrainDef> grains);
  // The grain is at its given position with its velocity at t_s (>= time_s(), else DefError):
  // it is added at the end of the drift of the first step whose end time t is >= t_s, before
  // that step's forces, at position_B + velocity_B (t - t_s) (free flight since t_s): bead
  // injection at the muzzle (EngineDef::beads are scheduled this way).
  void schedule_grain(double t_s, const GrainDef& grain);

  void step(std::uint64_t n = 1);

  double time_s() const;
  double dt_s() const;             // fixes the time step if not yet fixed
  double contact_time_s() const;   // t_c of the stiffest, lightest pair
  double max_stable_dt_s() const;  // t_c / ContactModelDef::min_dt_factor
  std::uint64_t step_count() const;
  std::size_t grain_count() const;
  SpinSample spin_at(double t_s) const;
  const EngineDef& def() const;
  PairParameters pair_parameters(MaterialId a, MaterialId b) const;
  EngineStats stats() const;

  // Read-only structure-of-arrays access (index = GrainIndex).
  const std::vector<Eigen::Vector3d>& positions_B() const;
  const std::vector<Eigen::Vector3d>& velocities_B() const;
  const std::vector<Eigen::Vector3d>& angular_velocities_B() const;
  const std::vector<double>& radii_m() const;
  const std::vector<double>& masses_kg() const;
  const std::vector<MaterialId>& materials() const;
  const std::vector<GrainState>& states() const;
  // Contact, wall and jet force on each grain at the last step (no rotating-frame terms).
  const std::vector<Eigen::Vector3d>& contact_forces_B() const;

  // Wall outputs of the last step: force exerted by the grains on each wall.
  const std::vector<Eigen::Vector3d>& plane_forces_B() const;  // per EngineDef::planes
  Eigen::Vector3d plate_force_B() const;
  double plate_resisting_force_n() const;  // along -direction_B (ICD PEN force_n, + = compression)
  double plate_extension_m() const;
  const std::vector<TaxelForce>& taxel_forces() const;  // per EngineDef::taxels

  // The contacts of the last force pass (the end of the last step), grains overlapping each
  // other or a wall (overlap > 0; a pair that only shares the dashpot of the half step before or
  // after its contact is not one), sorted by i, then the grains j, then the walls. Gathered on
  // demand from what the force pass keeps anyway: a step costs the same whether or not anyone
  // asks. Throws std::logic_error before the first step after construction, restore or
  // add_grain (has_contacts() says whether they are there).
  std::vector<ContactRecord> contacts() const;
  ContactCounts contact_counts() const;  // the sizes of contacts(), without building the list
  bool has_contacts() const;

  EnergyTerms energy() const;
  // Grain pairs (i < j) overlapping at the current positions, sorted; from the neighbour list.
  std::vector<std::pair<GrainIndex, GrainIndex>> touching_pairs() const;

  // Exact state (grains, time, step, contact histories of grains and walls, scheduled grains)
  // for bit-identical restart into an Engine built from the same EngineDef. deserialize throws
  // std::runtime_error naming the problem on truncated, corrupt or mismatched bytes.
  std::vector<std::uint8_t> serialize() const;
  void deserialize(std::span<const std::uint8_t> bytes);
  // FNV-1a over positions, velocities, angular velocities and time (determinism checks).
  std::uint64_t state_hash() const;

  void set_threads(int threads);
  // Wakes every sleeping grain now, from its frozen state (positions, zero velocities and the
  // contact histories unchanged: the state hash and energy() are the same before and after).
  void wake_all();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::twin
