// Builds the engine's walls from the laboratory geometry (ICD section 5): the six chamber planes,
// the penetrometer plate, the 12 vibrator patches and the 142 taxels, each on its plane.
#pragma once

#include "aosat/geometry/geometry.hpp"
#include "aosat/twin/defs.hpp"

namespace aosat::twin {

// Plane order: 0 floor (-Z, z = min), 1 ceiling (+Z), 2 -X, 3 +X, 4 -Y, 5 +Y.
enum ChamberPlane : int {
  floor_z_min = 0,
  ceiling_z_max,
  wall_x_min,
  wall_x_max,
  wall_y_min,
  wall_y_max
};

// Fills def.planes, def.plate (disabled until given a motion), def.vibrators (no commands) and
// def.taxels from lab. Every wall gets wall_material. Throws DefError if a vibrator or taxel does
// not lie on a chamber plane.
void add_chamber_walls(EngineDef& def, const geometry::Laboratory& lab, MaterialId wall_material);

}  // namespace aosat::twin
