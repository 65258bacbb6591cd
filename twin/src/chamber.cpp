// Chamber walls from the laboratory geometry (chamber.hpp; ICD section 5).
#include "aosat/twin/chamber.hpp"

#include <cmath>
#include <string>

namespace aosat::twin {
namespace {

// The plane that contains point p with normal n (both into the chamber), or -1.
int plane_of(const EngineDef& def, const Eigen::Vector3d& p, const Eigen::Vector3d& n,
             std::size_t first) {
  for (std::size_t i = first; i < def.planes.size(); ++i) {
    const auto& w = def.planes[i];
    if (w.normal_B.dot(n) > 0.999 && std::abs(w.normal_B.dot(p - w.point_B)) < 1e-6) return int(i);
  }
  return -1;
}

}  // namespace

void add_chamber_walls(EngineDef& def, const geometry::Laboratory& lab, MaterialId wall_material) {
  const std::size_t first = def.planes.size();
  const auto& b = lab.chamber;
  auto plane = [&](const char* name, const Eigen::Vector3d& point, const Eigen::Vector3d& normal) {
    def.planes.push_back(PlaneWallDef{name, point, normal, wall_material});
  };
  plane("floor", b.min_B, Eigen::Vector3d::UnitZ());
  plane("ceiling", b.max_B, -Eigen::Vector3d::UnitZ());
  plane("wall_x_min", b.min_B, Eigen::Vector3d::UnitX());
  plane("wall_x_max", b.max_B, -Eigen::Vector3d::UnitX());
  plane("wall_y_min", b.min_B, Eigen::Vector3d::UnitY());
  plane("wall_y_max", b.max_B, -Eigen::Vector3d::UnitY());

  const auto& pen = lab.penetrometer;
  def.plate.enabled = false;
  def.plate.home_centre_B = pen.plate_centre_B(0.0);
  def.plate.direction_B = pen.direction_B.normalized();
  def.plate.radius_m = 0.5 * pen.plate_diameter_m;
  def.plate.material = wall_material;

  for (const auto& v : lab.vibrators) {
    const int p = plane_of(def, v.position_B, v.normal_B, first);
    if (p < 0)
      throw DefError("vibrator " + std::to_string(v.id) + " does not lie on a chamber wall");
    VibratorDef d;
    d.id = v.id;
    d.plane_wall = p;
    d.centre_B = v.position_B;
    d.size_m = v.patch_size_m;
    def.vibrators.push_back(d);
  }
  for (const auto& t : lab.taxels) {
    const int p = plane_of(def, t.centre_B, t.normal_B, first);
    if (p < 0)
      throw DefError("taxel " + std::to_string(t.index) + " does not lie on a chamber wall");
    TaxelDef d;
    d.index = t.index;
    d.plane_wall = p;
    d.centre_B = t.centre_B;
    d.normal_B = t.normal_B.normalized();
    d.shear1_B = t.shear1_B;
    d.shear2_B = t.shear2_B;
    d.size_m = t.size_m;
    def.taxels.push_back(d);
  }
}

}  // namespace aosat::twin
