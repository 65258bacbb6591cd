// Fidelity presets of the synchronised twin (replay.hpp, docs/twin_replay.md "Presets").
#include <algorithm>
#include <cmath>
#include <sstream>

#include "aosat/replay/replay.hpp"
#include "aosat/twin/stability_limits.hpp"

namespace aosat::replay {

std::string Preset::describe() const {
  std::ostringstream os;
  os << "preset " << name << ":\n";
  if (region_half_width_m > 0)
    os << "  region: a box " << 2 * region_half_width_m * 1e3
       << " mm across around the plate axis, floor to lid (walls of the box are rigid: grains "
          "beyond it are not modelled)\n";
  else
    os << "  region: the whole chamber\n";
  if (keep_diameter_min_m > 0)
    os << "  grains: diameters >= " << keep_diameter_min_m * 1e3
       << " mm (smaller ones left out, their mass not replaced)\n";
  else
    os << "  grains: the full size distribution\n";
  if (overlap_fraction_max > 0)
    os << "  contacts: linear spring-dashpot, k_n sized to the run's loads (a 10 mm grain falling "
          "the region's height overlaps <= "
       << overlap_fraction_max * 100 << " % of its radius), dt = t_c / " << dt_factor << "\n";
  else
    os << "  contacts: linear spring-dashpot, k_n " << k_n_n_per_m << " N/m x stiffness scale "
       << stiffness_scale << ", dt = t_c / " << dt_factor << "\n";
  os << "  time: pushes up to " << time_scale_max << "x flight speed while the inertial number "
     << "stays <= " << inertial_number_max << "; stepped from when the plate is within "
     << idle_clearance_m * 1e3 << " mm of the bed\n";
  if (sleep)
    os << "  sleeping grains: on (asleep below " << sleep_field_fraction * 100
       << " % of the floor field, woken above " << wake_field_multiple
       << "x it, by a contact beginning or ending, or by a spin change)\n";
  else
    os << "  sleeping grains: off (every grain integrated every step)\n";
  os << "  ensemble: " << ensemble << " bed" << (ensemble == 1 ? "" : "s")
     << "; beds settled until at rest (at most " << settle_s << " s)\n";
  return os.str();
}

Preset preset_named(const std::string& name) {
  Preset p;
  p.name = name;
  if (name == "preview") {
    // A replay within minutes on two cores: a column around the plate, grains of 4 mm and up,
    // soft contacts, few steps per contact, pushes up to 10x faster in the dense-flow regime.
    p.region_half_width_m = 0.04;
    p.keep_diameter_min_m = 0.004;
    p.stiffness_scale = 1.0;
    p.overlap_fraction_max = 0.05;
    p.dt_factor = 15.0;
    p.inertial_number_max = 0.1;
    p.time_scale_max = 10.0;
    p.sleep = true;
    p.ensemble = 1;
    p.settle_s = 120.0;
  } else if (name == "standard") {
    p.region_half_width_m = 0.05;
    p.keep_diameter_min_m = 0.003;
    p.stiffness_scale = 1.0;
    p.overlap_fraction_max = 0.01;
    p.dt_factor = 30.0;
    p.inertial_number_max = 1e-2;
    p.time_scale_max = 3.0;
    p.sleep = true;
    p.ensemble = 3;
    p.settle_s = 300.0;
  } else if (name == "science") {
    // The reference: no reduction of region, grains, stiffness, time or integration (no
    // sleeping grains).
    p.region_half_width_m = 0.0;
    p.keep_diameter_min_m = 0.0;
    p.stiffness_scale = 1.0;
    p.dt_factor = 50.0;
    p.inertial_number_max = 1e-3;
    p.time_scale_max = 1.0;
    p.ensemble = 5;
    p.settle_s = 900.0;
  } else {
    throw ReplayError("unknown preset '" + name + "' (preview, standard, science)");
  }
  return p;
}

Preset preset_for(const std::string& name, const std::string& experiment_kind) {
  Preset p = preset_named(name);
  if (experiment_kind == "penetrometer") return p;  // the presets above are its recipe
  if (experiment_kind == "bead_impact") {
    // An impact is over in milliseconds and is inertial, not quasi-static: flight speed; the
    // crater's region is the muzzle's neighbourhood (a 40 mm crater needs ~2 crater radii).
    p.time_scale_max = 1.0;
    if (p.region_half_width_m > 0) p.region_half_width_m = std::max(p.region_half_width_m, 0.05);
    return p;
  }
  throw ReplayError("preset " + name + ": no scene recipe for the experiment kind '" +
                    experiment_kind + "' (penetrometer, bead_impact)");
}

std::string preset_fidelity_keys(const Preset& preset, double field_m_s2) {
  if (!preset.sleep || !(field_m_s2 > 0)) return {};
  std::ostringstream os;
  os.precision(17);
  os << "sleep = true\nsleep_acceleration_m_s2 = " << preset.sleep_field_fraction * field_m_s2
     << "\nwake_acceleration_m_s2 = " << preset.wake_field_multiple * field_m_s2
     << "\nsleep_field_change_m_s2 = " << preset.sleep_field_fraction * field_m_s2 << "\n";
  return os.str();
}

TimeScale choose_time_scale(const Preset& preset, double push_speed_m_s,
                            double inertial_speed_m_s) {
  if (!(preset.inertial_number_max <= twin::kInertialNumberCollisional)) {
    std::ostringstream os;
    os << "preset " << preset.name << ": inertial number bound " << preset.inertial_number_max
       << " is above " << twin::kInertialNumberCollisional
       << " (collisional flow, GDR MiDi 2004): a push sped up that far no longer maps back to "
          "flight time";
    throw ReplayError(os.str());
  }
  TimeScale t;
  const double v = std::abs(push_speed_m_s);
  if (!(v > 0)) return t;
  const double i_flight = inertial_speed_m_s > 0 ? v / inertial_speed_m_s : INFINITY;
  t.scale =
      std::clamp(preset.inertial_number_max / i_flight, 1.0, std::max(1.0, preset.time_scale_max));
  t.inertial_number = i_flight * t.scale;
  if (i_flight > preset.inertial_number_max) {
    std::ostringstream os;
    os << "warning: the push at flight speed has inertial number " << i_flight
       << ", above the preset's bound " << preset.inertial_number_max
       << ": run at 1x (not quasi-static: the force depends on the push speed)";
    t.warning = os.str();
  }
  return t;
}

}  // namespace aosat::replay
