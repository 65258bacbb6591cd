// Fidelity presets of the synchronised twin (replay.hpp, docs/twin_replay.md "Presets").
#include <sstream>

#include "aosat/replay/replay.hpp"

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
  os << "  contacts: linear spring-dashpot, k_n " << k_n_n_per_m << " N/m x stiffness scale "
     << stiffness_scale << ", dt = t_c / " << dt_factor << "\n";
  os << "  time: pushes up to " << time_scale_max << "x flight speed while the inertial number "
     << "stays <= " << inertial_number_max << "; stepped from when the plate is within "
     << idle_clearance_m * 1e3 << " mm of the bed\n";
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
    p.region_half_width_m = 0.025;
    p.keep_diameter_min_m = 0.004;
    p.stiffness_scale = 0.25;
    p.dt_factor = 15.0;
    p.inertial_number_max = 0.1;
    p.time_scale_max = 10.0;
    p.ensemble = 1;
    p.settle_s = 400.0;
  } else if (name == "standard") {
    p.region_half_width_m = 0.04;
    p.keep_diameter_min_m = 0.003;
    p.stiffness_scale = 0.25;
    p.dt_factor = 30.0;
    p.inertial_number_max = 1e-2;
    p.time_scale_max = 3.0;
    p.ensemble = 3;
    p.settle_s = 600.0;
  } else if (name == "science") {
    // The reference: no reduction of region, grains, stiffness or time.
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

}  // namespace aosat::replay
