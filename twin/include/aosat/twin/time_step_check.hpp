// What the time step costs in restitution. The contact law reaches its e_n only in the limit of
// many steps per contact; near the smallest allowed factor (ContactModelDef::min_dt_factor) a
// strongly damped pair comes out several per cent low (e_n = 0.3 at t_c / dt = 10: about 6 %).
// check_time_step_restitution measures it rather than estimating it: for every pair of materials
// the scene's grains use (the lightest grain of each, as the time step does) and every wall
// material, it simulates a head-on collision with the engine itself (its contact law and its
// integrator, at the engine's dt) and compares the restitution with the pair's e_n. The spin,
// fields, friction and cohesion are left out: they do not enter a head-on normal impact's e_n.
// Physics: docs/twin_physics.md "Time step".
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "aosat/twin/engine.hpp"

namespace aosat::twin {

// Relative restitution error above which set-up and `aosat twin` warn.
constexpr double kRestitutionWarnRelative = 0.01;

struct RestitutionCheck {
  MaterialId a = 0;
  MaterialId b = 0;           // the other grain's material, or the wall's
  bool wall = false;          // b is a wall material (the grain hits a plane)
  std::string name;           // "regolith-regolith", "regolith-wall(aluminium)"
  double target_e_n = 0;      // the pair's e_n (mixed, after [[pair]] overrides)
  double measured_e_n = 0;    // separation speed / approach speed, simulated
  double relative_error = 0;  // (measured - target) / target
  double impact_speed_m_s = 0;
  double contact_duration_s = 0;  // simulated (overlap > 0), interpolated between steps
  double steps_per_contact = 0;   // contact_duration_s / dt
  std::uint64_t steps = 0;        // steps the probe ran
};

struct TimeStepReport {
  double dt_s = 0;
  double contact_time_s = 0;  // Engine::contact_time_s: t_c of the stiffest, lightest pair
  double dt_factor = 0;       // contact_time_s / dt_s
  std::vector<RestitutionCheck> pairs;
  std::size_t worst = 0;  // index in pairs of the largest |relative_error|
  const RestitutionCheck& worst_pair() const { return pairs.at(worst); }
  bool warn() const;  // |worst relative_error| > kRestitutionWarnRelative
  // One line per pair and, if warn(), a warning that says what to do; for set-up logs and the CLI.
  std::string summary() const;
};

// Runs the probes for the engine's time step (fixes it if not yet fixed). Throws DefError if the
// engine has neither grains nor EngineDef::min_radius_m (no time step).
TimeStepReport check_time_step_restitution(const Engine& engine);

}  // namespace aosat::twin
