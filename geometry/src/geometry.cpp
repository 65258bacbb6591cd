#include "aosat/geometry/geometry.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>

#include "aosat/common/toml_config.hpp"

namespace aosat::embedded {
extern const char* const geometry_toml;
}

namespace aosat::geometry {

using config::Table;

bool Camera::project(const Eigen::Vector3d& r_B, Eigen::Vector2d& pixel) const {
  const Eigen::Vector3d r_C = to_camera(r_B);
  if (r_C.z() <= 1e-9) return false;
  pixel = {fx_px * r_C.x() / r_C.z() + cx_px, fy_px * r_C.y() / r_C.z() + cy_px};
  return true;
}

Eigen::Vector3d Camera::ray_B(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector3d d_C((pixel.x() - cx_px) / fx_px, (pixel.y() - cy_px) / fy_px, 1.0);
  return (R_C_from_B.transpose() * d_C).normalized();
}

Eigen::Matrix3d Camera::intrinsic_matrix() const {
  Eigen::Matrix3d k;
  k << fx_px, 0, cx_px, 0, fy_px, cy_px, 0, 0, 1;
  return k;
}

const Camera& Laboratory::camera(int id) const {
  for (const auto& c : cameras)
    if (c.id == id) return c;
  throw std::out_of_range("no camera " + std::to_string(id) + " in the laboratory geometry");
}

const LaserSheet& Laboratory::laser(int id) const {
  for (const auto& l : lasers)
    if (l.id == id) return l;
  throw std::out_of_range("no laser sheet " + std::to_string(id) + " in the laboratory geometry");
}

namespace {

Eigen::Vector3d unit(const Table& t, std::string_view key) {
  Eigen::Vector3d v = t.vec3(key);
  if (v.norm() < 1e-12) t.fail(key, "direction must be non-zero");
  return v.normalized();
}

Camera read_camera(const Table& t, const Table* defaults) {
  t.allow_only({"id", "position_m", "forward", "down", "width_px", "height_px", "fx_px", "fy_px",
                "cx_px", "cy_px", "distortion"});
  Camera c;
  auto num = [&](std::string_view k, double fallback) {
    if (t.has(k)) return t.number(k);
    if (defaults && defaults->has(k)) return defaults->number(k);
    return fallback;
  };
  c.id = static_cast<int>(t.integer("id"));
  c.position_B = t.vec3("position_m");
  c.width_px = static_cast<int>(num("width_px", 640));
  c.height_px = static_cast<int>(num("height_px", 480));
  c.fx_px = num("fx_px", 600);
  c.fy_px = num("fy_px", 600);
  c.cx_px = num("cx_px", 319.5);
  c.cy_px = num("cy_px", 239.5);
  const Table* dist_src = t.has("distortion") ? &t : (defaults && defaults->has("distortion") ? defaults : nullptr);
  if (dist_src) {
    auto d = dist_src->numbers("distortion");
    if (d.size() != 5) dist_src->fail("distortion", "expected 5 coefficients k1 k2 p1 p2 k3");
    for (int i = 0; i < 5; ++i) c.distortion[i] = d[i];
  }
  const Eigen::Vector3d z = unit(t, "forward");
  Eigen::Vector3d y = unit(t, "down");
  if (std::abs(z.dot(y)) > 1e-6) t.fail("down", "must be perpendicular to forward");
  const Eigen::Vector3d x = y.cross(z);  // camera frame: x right, y down, z forward
  c.R_C_from_B.row(0) = x.transpose();
  c.R_C_from_B.row(1) = y.transpose();
  c.R_C_from_B.row(2) = z.transpose();
  return c;
}

}  // namespace

Laboratory parse_laboratory(const std::string& text, const std::string& source) {
  const toml::table root = config::parse(text, source);
  const Table top(root, source);
  top.allow_only({"chamber", "spin", "regolith", "camera", "camera_defaults", "laser", "imu",
                  "penetrometer", "skin", "vibrators", "bead_deployer", "gas_jet"});
  Laboratory lab;

  const Table chamber = top.sub("chamber");
  chamber.allow_only({"min_m", "max_m"});
  lab.chamber.min_B = chamber.vec3("min_m");
  lab.chamber.max_B = chamber.vec3("max_m");
  if (!(lab.chamber.max_B.array() > lab.chamber.min_B.array()).all())
    chamber.fail("max_m", "must exceed min_m on every axis");

  if (auto spin = top.sub_if("spin")) {
    spin->allow_only({"axis"});
    lab.spin_axis_B = unit(*spin, "axis");
  }
  if (auto reg = top.sub_if("regolith")) {
    reg->allow_only({"grain_density_kg_m3", "diameter_min_m", "diameter_max_m",
                     "size_distribution_exponent"});
    lab.grain_density_kg_m3 = reg->number_in("grain_density_kg_m3", 100, 20000);
    lab.grain_diameter_min_m = reg->number_in("diameter_min_m", 1e-5, 0.05);
    lab.grain_diameter_max_m = reg->number_in("diameter_max_m", lab.grain_diameter_min_m, 0.05);
    lab.size_distribution_exponent = reg->number_or("size_distribution_exponent", -3.0);
  }

  std::optional<Table> cam_defaults = top.sub_if("camera_defaults");
  if (cam_defaults)
    cam_defaults->allow_only({"width_px", "height_px", "fx_px", "fy_px", "cx_px", "cy_px", "distortion"});
  for (const auto& t : top.array_of_tables("camera"))
    lab.cameras.push_back(read_camera(t, cam_defaults ? &*cam_defaults : nullptr));

  for (const auto& t : top.array_of_tables("laser")) {
    t.allow_only({"id", "normal", "offset_m"});
    LaserSheet l;
    l.id = static_cast<int>(t.integer("id"));
    l.normal_B = unit(t, "normal");
    l.offset_m = t.number("offset_m");
    lab.lasers.push_back(l);
  }
  for (const auto& t : top.array_of_tables("imu")) {
    t.allow_only({"name", "position_m"});
    lab.imus.push_back({t.string("name"), t.vec3("position_m"), Eigen::Matrix3d::Identity()});
  }

  const Table pen = top.sub("penetrometer");
  pen.allow_only({"axis_xy_m", "direction", "plate_diameter_m", "tip_home_z_m", "stroke_m"});
  auto xy = pen.numbers("axis_xy_m");
  if (xy.size() != 2) pen.fail("axis_xy_m", "expected 2 numbers");
  lab.penetrometer.axis_xy_B = {xy[0], xy[1]};
  lab.penetrometer.direction_B = unit(pen, "direction");
  lab.penetrometer.plate_diameter_m = pen.number_in("plate_diameter_m", 1e-3, 0.2);
  lab.penetrometer.tip_home_z_m = pen.number("tip_home_z_m");
  lab.penetrometer.stroke_m = pen.number_in("stroke_m", 0.0, 1.0);

  const Table skin = top.sub("skin");
  skin.allow_only({"floor_columns_x", "floor_rows_y", "pitch_m", "floor_centre_m", "wall_taxels",
                   "wall_y_m", "wall_x_m", "wall_first_height_m"});
  const int cols = static_cast<int>(skin.integer("floor_columns_x"));
  const int rows = static_cast<int>(skin.integer("floor_rows_y"));
  const double pitch = skin.number_in("pitch_m", 1e-4, 0.1);
  const Eigen::Vector3d floor_c = skin.vec3("floor_centre_m");
  int index = 0;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      Taxel t;
      t.index = index++;
      t.centre_B = floor_c + Eigen::Vector3d((c - (cols - 1) / 2.0) * pitch, (r - (rows - 1) / 2.0) * pitch, 0);
      t.normal_B = Eigen::Vector3d::UnitZ();
      t.shear1_B = Eigen::Vector3d::UnitX();
      t.shear2_B = Eigen::Vector3d::UnitY();
      t.size_m = pitch;
      lab.taxels.push_back(t);
    }
  }
  const int wall_n = static_cast<int>(skin.integer("wall_taxels"));
  const double wall_y = skin.number("wall_y_m");
  const double wall_x = skin.number("wall_x_m");
  const double first_h = skin.number("wall_first_height_m");
  for (int i = 0; i < wall_n; ++i) {
    Taxel t;
    t.index = index++;
    t.centre_B = {wall_x, wall_y, lab.chamber.min_B.z() + first_h + i * pitch};
    t.normal_B = Eigen::Vector3d::UnitY();  // -Y wall, normal into the chamber
    t.shear1_B = Eigen::Vector3d::UnitX();
    t.shear2_B = Eigen::Vector3d::UnitZ();
    t.size_m = pitch;
    lab.taxels.push_back(t);
  }

  const Table vib = top.sub("vibrators");
  vib.allow_only({"height_above_floor_m", "positions_along_wall_m", "patch_size_m"});
  const double vz = lab.chamber.min_B.z() + vib.number("height_above_floor_m");
  const auto along = vib.numbers("positions_along_wall_m");
  const double patch = vib.number_or("patch_size_m", 0.02);
  // Walls in the order -X, +X, -Y, +Y; three vibrators each (ids 0..11).
  int vid = 0;
  const struct { int axis; double side; } walls[] = {{0, -1}, {0, +1}, {1, -1}, {1, +1}};
  for (const auto& w : walls) {
    for (double a : along) {
      Vibrator v;
      v.id = vid++;
      v.position_B = Eigen::Vector3d(0, 0, vz);
      v.position_B[w.axis] = w.side < 0 ? lab.chamber.min_B[w.axis] : lab.chamber.max_B[w.axis];
      v.position_B[1 - w.axis] = a;
      v.normal_B = Eigen::Vector3d::Zero();
      v.normal_B[w.axis] = -w.side;
      v.patch_size_m = patch;
      lab.vibrators.push_back(v);
    }
  }

  const Table bead = top.sub("bead_deployer");
  bead.allow_only({"muzzle_m", "direction", "bead_diameter_m", "bead_density_kg_m3"});
  lab.bead_muzzle = {bead.vec3("muzzle_m"), unit(bead, "direction")};
  lab.bead_diameter_m = bead.number_in("bead_diameter_m", 1e-4, 0.05);
  lab.bead_density_kg_m3 = bead.number_in("bead_density_kg_m3", 100, 30000);

  const Table gas = top.sub("gas_jet");
  gas.allow_only({"nozzle_m", "direction", "tank_volume_m3", "tank_start_pa"});
  lab.gas_jet = {gas.vec3("nozzle_m"), unit(gas, "direction")};
  lab.gas_tank_volume_m3 = gas.number("tank_volume_m3");
  lab.gas_tank_start_pa = gas.number("tank_start_pa");
  return lab;
}

Laboratory load_laboratory(const std::filesystem::path& file) {
  std::ifstream probe(file);
  if (!probe) throw config::ConfigError(file.string() + ": cannot open geometry file");
  std::ostringstream text;
  text << probe.rdbuf();
  return parse_laboratory(text.str(), file.string());
}

Laboratory nominal_laboratory() { return parse_laboratory(embedded::geometry_toml, "configs/geometry.toml (embedded)"); }

}  // namespace aosat::geometry
