// Definition structs of the DEM twin engine (Box2D-style: plain data with documented units and
// defaults, validated once when the Engine is created; a bad value throws DefError naming the
// parameter, its value and the bound it broke). Frames: B = body frame = chamber coordinates
// (geometry.hpp); every position, velocity and angular velocity here is in B. SI units.
// Model sources for every parameter: docs/twin_physics.md.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "aosat/twin/spin_state.hpp"

namespace aosat::twin {

// A definition broke a bound; what() names the parameter, the value and the bound.
class DefError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

using MaterialId = std::uint16_t;

// Surface and bulk properties of one material (regolith grains, aluminium beads, chamber walls,
// fabric coupons). Pair values are mixed from the two materials (docs/twin_physics.md, "Mixing")
// unless a PairOverride names the pair.
struct MaterialDef {
  std::string name = "regolith";
  double density_kg_m3 = 3000.0;  // ICD section 5 regolith grain density
  double e_n = 0.8;               // normal restitution, (0, 1] (Schwartz et al. 2012 eps_n)
  double e_t = 0.8;               // tangential restitution, (0, 1]; 1 = undamped (eps_t)
  double mu_s = 0.6;              // static (Coulomb) friction coefficient, >= 0
  double mu_r = 0.1;              // rolling friction coefficient (Zhang et al. 2017), >= 0
  double mu_t = 0.1;              // twisting friction coefficient (Zhang et al. 2017), >= 0
  double beta = 0.5;              // shape parameter: contact radius = beta * reduced radius, (0, 1]
  double surface_energy_j_m2 = 0.0;  // cohesion (DMT pull-off 4 pi gamma R*), >= 0
  // Per-material normal stiffness for the linear law; 0 = use ContactModelDef::k_n_n_per_m.
  double k_n_n_per_m = 0.0;
  // Elastic constants for the Hertz law (softened values are usual, see stiffness_scale).
  double youngs_modulus_pa = 1.0e8;
  double poisson_ratio = 0.25;
};

// Replaces the mixed value of a pair of materials for the fields that are set.
struct PairOverride {
  MaterialId a = 0;
  MaterialId b = 0;
  std::optional<double> e_n, e_t, mu_s, mu_r, mu_t, beta, surface_energy_j_m2, k_n_n_per_m;
};

enum class NormalLaw { linear, hertz };

// Tangential stiffness of the Hertz law (docs/twin_physics.md "Tangential"): mindlin k_t =
// 8 G* sqrt(R* overlap) (Mindlin 1949, no-slip; LAMMPS pair granular `tangential mindlin`), or
// constant k_t = k_t_over_k_n * k_n_n_per_m (LAMMPS `linear_history`). The linear law always uses
// the constant one.
enum class HertzTangential { mindlin, constant };

struct ContactModelDef {
  NormalLaw law = NormalLaw::linear;
  // Linear law: default normal stiffness (PKDGRAV-style global k_n, Schwartz et al. 2012 sec. 2.2).
  double k_n_n_per_m = 1000.0;
  // Tangential stiffness k_t = ratio * k_n (2/7 makes the tangential and normal oscillation
  // periods of a sphere equal; Schwartz et al. 2012, Zhang et al. 2017).
  double k_t_over_k_n = 2.0 / 7.0;
  // Fidelity knob: multiplies every stiffness (k_n, Young's moduli). Softer contacts allow a
  // longer time step (dt ~ k^-1/2) at the cost of larger overlaps; restitution e_n is kept
  // because the damping is recomputed from e_n and the softened stiffness.
  double stiffness_scale = 1.0;
  // dt = t_c / dt_factor, t_c the contact time of the stiffest, lightest pair. Must be >=
  // min_dt_factor; 50 is the usual safety factor (Schwartz et al. 2012 use t_c/dt ~ 30-50).
  double dt_factor = 50.0;
  // Explicit time step [s]; 0 = derive from dt_factor. Refused if above t_c / min_dt_factor.
  double dt_s = 0.0;
  // Hertz contact time depends on impact speed: t_c is taken at this (largest expected) speed.
  double hertz_reference_speed_m_s = 1.0;
  HertzTangential hertz_tangential = HertzTangential::mindlin;
  // Mindlin tangential dashpot eta_t = ratio * eta_n, eta_n the Tsuji normal dashpot coefficient
  // alpha(e_n) sqrt(m_red K) overlap^(1/4) (LAMMPS `damping tsuji` with x_gamma,t; Tsuji et al.
  // 1992 take eta_t = eta_n, ratio 1). e_t is used by the linear and constant-k_t laws only.
  double hertz_tangential_damping_ratio = 1.0;
  // Which physics are on (fidelity knobs, docs/twin_physics.md "Fidelity knobs").
  bool tangential = true;
  bool rolling = true;
  bool twisting = true;
  bool cohesion = true;  // only matters where surface_energy_j_m2 > 0

  static constexpr double min_dt_factor = 10.0;  // fewer steps per contact are refused
};

// A plane wall: the half-space n_B . (r_B - point_B) >= 0 is inside the chamber.
struct PlaneWallDef {
  std::string name;
  Eigen::Vector3d point_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_B = Eigen::Vector3d::UnitZ();  // unit, into the chamber
  MaterialId material = 0;
  // A wall that opens (the regolith stowage door, ICD EVENT type 5 DOOR): from the first force
  // pass at t >= open_at_s it touches no grain (its contact histories end, its force is zero)
  // and it does not close again. Infinity: a fixed wall.
  double open_at_s = std::numeric_limits<double>::infinity();
};

// A flat circular plate (the penetrometer) driven along axis_B by a position time series.
// Both faces and the rim are solid (sphere-disk closest point). Its contact force is reported
// every step.
struct PlateWallDef {
  bool enabled = false;
  std::string name = "penetrometer";
  Eigen::Vector3d home_centre_B{0.05, 0.05, 0.03};  // plate face centre at extension 0
  Eigen::Vector3d direction_B{0.0, 0.0, -1.0};      // unit, extension direction (face normal)
  double radius_m = 0.010;
  // Rod extension [m] at times t_s (strictly increasing), linearly interpolated, held constant
  // outside; one sample = a fixed plate. The plate velocity is the slope.
  std::vector<double> t_s{0.0};
  std::vector<double> extension_m{0.0};
  MaterialId material = 0;
};

// One command to a vibrator (ICD EVENT type 1).
struct VibratorCommand {
  double t_s = 0.0;
  bool on = false;
  double freq_hz = 0.0;
  double amplitude_m = 0.0;  // peak displacement along the wall normal
};

// A square patch of a plane wall that oscillates along the wall normal: u(t) = A sin(2 pi f (t -
// t_on)) while on. Grains touching the patch see the displaced wall and its velocity.
struct VibratorDef {
  int id = 0;
  int plane_wall = 0;  // index into EngineDef::planes
  Eigen::Vector3d centre_B = Eigen::Vector3d::Zero();
  double size_m = 0.02;                   // square side
  std::vector<VibratorCommand> commands;  // by time; empty = never on
};

// A sensing patch of a plane wall: the contact forces of grains whose contact point lies in the
// square are summed and reported as normal (compression > 0) and two shear components.
struct TaxelDef {
  int index = 0;
  int plane_wall = 0;  // index into EngineDef::planes
  Eigen::Vector3d centre_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_B = Eigen::Vector3d::UnitZ();  // into the chamber
  Eigen::Vector3d shear1_B = Eigen::Vector3d::UnitX();
  Eigen::Vector3d shear2_B = Eigen::Vector3d::UnitY();
  double size_m = 0.01;
};

// Gas jet as an implicit forcing (paper sec. 5.3, "external grain-forcing"): while active, a grain
// within the cone of half angle half_angle_rad about direction_B from nozzle_B feels a force
//   F = p(t, d) * pi r^2 along the ray from the nozzle,
//   p(t, d) = pressure_pa * exp(-(t - t_open_s) / decay_time_s) / (1 + (d / length_scale_m)^2),
// for t_open_s <= t < t_open_s + open_s (the valve is open; the exponential is the tank
// blow-down). The pulse acts on the grain centre (no torque).
struct GasJetPulseDef {
  double t_open_s = 0.0;
  double open_s = 0.0;  // valve open time (ICD EVENT type 2 valve_open_ms)
  Eigen::Vector3d nozzle_B{0.05, -0.05, 0.03};
  Eigen::Vector3d direction_B{0.0, 0.0, -1.0};
  double half_angle_rad = 0.35;
  double pressure_pa = 600.0;  // tank pressure at the start (ICD EVENT tank_pa)
  double decay_time_s = 0.05;
  double length_scale_m = 0.01;
};

// One bead of the bead deployer (ICD EVENT type 3 BEAD; ICD section 5: ten 2.5 mm aluminium
// spheres, muzzle at (-0.05, 0.05, 0.03) m firing along -Z at 0.10 to 1.0 m/s). The bead leaves
// muzzle_B at t_s with velocity_B (no spin) and flies freely to the end of that step, where it
// becomes a grain (Engine::schedule_grain); its mass is density_kg_m3 4/3 pi radius_m^3.
struct BeadShotDef {
  int index = 0;  // deployer slot (ICD BEAD index, 0..9)
  double t_s = 0.0;
  Eigen::Vector3d muzzle_B{-0.05, 0.05, 0.03};
  Eigen::Vector3d velocity_B{0.0, 0.0, -0.5};
  double radius_m = 0.00125;
  double density_kg_m3 = 2700.0;
  MaterialId material = 0;  // surface properties (friction, restitution) of the bead
};

// Active region (fidelity knob): grains outside the box are frozen (kept as fixed obstacles, not
// integrated) or removed (taken out of contacts and integration; indices stay valid).
enum class OutsideRegion { frozen, removed };
struct ActiveRegionDef {
  bool enabled = false;
  Eigen::Vector3d min_B{-0.10, -0.10, -0.16};
  Eigen::Vector3d max_B{0.10, 0.10, 0.04};
  OutsideRegion outside = OutsideRegion::frozen;
};

// Sleeping grains (fidelity knob, docs/twin_physics.md "Sleeping grains"): the per-body sleep of
// rigid-body engines (Box2D's b2_linearSleepTolerance / b2_timeToSleep, ODE's auto-disable,
// Bullet's deactivation; Erleben 2004, PhD thesis, ch. 10) adapted to soft spheres, per grain
// rather than per island (a settled bed is one island: a touch anywhere would wake all of it).
// A grain whose speed, surface spin speed |w| r and net acceleration (contacts, walls and the
// rotating-frame field together; its angular acceleration times r likewise) stay below the
// thresholds for after_s falls asleep: it is held at rest in B (v = w = 0), is not integrated, and
// its contacts with other resting grains are neither evaluated nor changed (their history springs
// frozen). It wakes, from exactly the frozen state, the step
//  - a contact of it begins or ends (with an awake grain, a wall, the plate or a vibrator patch:
//    the contact-begin/end rule of Box2D's islands),
//  - its net acceleration (contacts with awake grains, walls, the plate, the gas jet, the field)
//    exceeds wake_acceleration_m_s2, or
//  - the body-frame field at its position (centrifugal, Euler, uniform) has changed by more than
//    field_change_m_s2 since it fell asleep (a spin change).
// A sleeping grain holds an imbalance below wake_acceleration_m_s2 without moving: the elastic
// displacement it forgoes is about m a_wake / k_n (a_wake (t_c / pi)^2), the figure to size it by.
// Thresholds are absolute (the defaults suit the chamber at 1-3 RPM, field ~1e-2 m/s^2: sleep at
// 3 %, wake at 10 % of the field).
struct SleepDef {
  bool enabled = false;
  double acceleration_m_s2 = 5.0e-4;       // |a| and |alpha| r below this (to fall asleep)
  double wake_acceleration_m_s2 = 1.5e-3;  // |a| or |alpha| r above this wakes (> the above)
  double field_change_m_s2 = 5.0e-4;       // |field now - field when it fell asleep| wakes
  // |v| and |w| r below this. 0: acceleration_m_s2 t_c / pi, the speed of a contact oscillation
  // (period 2 t_c) whose acceleration is acceleration_m_s2: a grain put to sleep at that speed
  // changes its neighbours' dashpot forces by about the sleep threshold, not the wake one.
  double speed_m_s = 0.0;
  double after_s = 0.05;  // all below for this long (rounded up to steps, >= 1)
};

struct EngineDef {
  std::vector<MaterialDef> materials{MaterialDef{}};
  std::vector<PairOverride> pair_overrides;
  ContactModelDef contact;
  SpinStateSeries spin;  // chamber rotation omega_BN_B(t); default: not spinning
  bool coriolis = true;  // fidelity knob: Coriolis term of the rotating frame
  // A uniform body acceleration in B (m/s^2), added to the rotating-frame terms: a ground test
  // under gravity, or a uniform-field comparison (the LAMMPS peer's fix gravity). Default none:
  // in orbit the chamber's field is the spin's alone (self-gravity is many orders below it).
  Eigen::Vector3d uniform_acceleration_B_m_s2 = Eigen::Vector3d::Zero();
  std::vector<PlaneWallDef> planes;
  PlateWallDef plate;
  std::vector<VibratorDef> vibrators;
  std::vector<TaxelDef> taxels;
  std::vector<GasJetPulseDef> gas_jets;
  std::vector<BeadShotDef> beads;  // scheduled when the Engine is made
  ActiveRegionDef active_region;
  // Neighbour search: Verlet skin as a fraction of the smallest radius; the list is rebuilt when
  // a grain has moved more than half the skin.
  double skin_over_min_radius = 0.3;
  SleepDef sleep;
  // OpenMP threads; 0 = OpenMP default. Results are bit-identical for any thread count: each loop
  // splits its grains into contiguous blocks and sums in a fixed order (pair_forces.cpp).
  int threads = 0;
  // Smallest and largest radius the engine will be asked to hold; used to size the time step
  // before any grain exists (0 = take them from the grains at the first step).
  double min_radius_m = 0.0;
  double max_radius_m = 0.0;
};

// Throws DefError naming the first parameter out of bounds.
void validate(const EngineDef& def);

}  // namespace aosat::twin
