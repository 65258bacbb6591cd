#include "aosat/twin/scene_config.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "aosat/common/toml_config.hpp"
#include "aosat/twin/chamber.hpp"
#include "aosat/twin/checkpoint.hpp"
#include "aosat/twin/lammps_data.hpp"

namespace aosat::twin {
namespace {

using config::Table;

MaterialDef read_material(const Table& t) {
  t.allow_only({"name", "density_kg_m3", "e_n", "e_t", "mu_s", "mu_r", "mu_t", "beta",
                "surface_energy_j_m2", "k_n_n_per_m", "youngs_modulus_pa", "poisson_ratio"});
  MaterialDef m;
  m.name = t.string("name");
  m.density_kg_m3 = t.number_in_or("density_kg_m3", 1.0, 1e5, m.density_kg_m3);
  m.e_n = t.number_in_or("e_n", 1e-6, 1.0, m.e_n);
  m.e_t = t.number_in_or("e_t", 1e-6, 1.0, m.e_t);
  m.mu_s = t.number_in_or("mu_s", 0.0, 10.0, m.mu_s);
  m.mu_r = t.number_in_or("mu_r", 0.0, 10.0, m.mu_r);
  m.mu_t = t.number_in_or("mu_t", 0.0, 10.0, m.mu_t);
  m.beta = t.number_in_or("beta", 1e-6, 1.0, m.beta);
  m.surface_energy_j_m2 = t.number_in_or("surface_energy_j_m2", 0.0, 10.0, m.surface_energy_j_m2);
  m.k_n_n_per_m = t.number_in_or("k_n_n_per_m", 0.0, 1e12, m.k_n_n_per_m);
  m.youngs_modulus_pa = t.number_in_or("youngs_modulus_pa", 1.0, 1e13, m.youngs_modulus_pa);
  m.poisson_ratio = t.number_in_or("poisson_ratio", -0.99, 0.5, m.poisson_ratio);
  return m;
}

int material_index(const Table& t, std::string_view key, const std::vector<std::string>& names,
                   int fallback) {
  if (!t.has(key)) return fallback;
  const auto name = t.string(key);
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<int>(i);
  std::string known;
  for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
  t.fail(key, "unknown material '" + name + "' (materials: " + known + ")");
}

std::string num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

// Entry k of the array `key` (the error names the key, the entry and the bound).
void check_each(const Table& t, std::string_view key, const std::vector<double>& v, double lo,
                double hi) {
  for (std::size_t k = 0; k < v.size(); ++k)
    if (!(v[k] >= lo && v[k] <= hi))
      t.fail(key, "entry " + std::to_string(k) + " = " + num(v[k]) + " outside [" + num(lo) + ", " +
                      num(hi) + "]");
}

void check_increasing(const Table& t, std::string_view key, const std::vector<double>& v) {
  for (std::size_t k = 1; k < v.size(); ++k)
    if (!(v[k] > v[k - 1]))
      t.fail(key, "times must be strictly increasing (entry " + std::to_string(k) + " = " +
                      num(v[k]) + " after " + num(v[k - 1]) + ")");
}

void check_length(const Table& t, std::string_view key, std::size_t n, std::size_t n_t) {
  if (n != n_t)
    t.fail(key,
           "needs one value per t_s entry (" + std::to_string(n_t) + "), got " + std::to_string(n));
}

// ICD section 5: the bead deployer holds ten beads (EVENT BEAD index 0..9) and fires them at
// 0.10 to 1.0 m/s.
constexpr int kBeadCount = 10;
constexpr double kBeadSpeedMin_m_s = 0.10, kBeadSpeedMax_m_s = 1.0;
// ICD EVENT GASJET valve_open_ms is a u16.
constexpr double kValveOpenMax_s = 65.535;
// Sanity bounds of the vibrator commands (the ICD gives none): a patch moving more than a
// millimetre, or faster than 10 kHz, is a units mistake (amplitude_um read as m, say).
constexpr double kVibratorAmplitudeMax_m = 1e-3, kVibratorFreqMax_hz = 1e4;
// A vibrator period must span this many time steps (build_engine), or the patch motion aliases.
constexpr double kStepsPerVibratorPeriodMin = 20.0;

}  // namespace

Scene parse_scene(const std::string& text, const std::string& source_name,
                  const std::filesystem::path& base_dir) {
  const toml::table root_table = config::parse(text, source_name);
  const Table root(root_table, source_name);
  root.allow_only({"scene", "material", "pair", "contact", "walls", "penetrometer", "door",
                   "vibrator", "gas_jet", "bead", "spin", "field", "grains", "fidelity", "output"});
  Scene s;
  s.text = text;
  auto resolve = [&](const std::string& p) {
    std::filesystem::path path(p);
    return path.is_absolute() || base_dir.empty() ? path : base_dir / path;
  };

  const Table sc = root.sub("scene");
  sc.allow_only({"name", "description", "geometry", "duration_s", "threads"});
  s.name = sc.string("name");
  s.description = sc.string_or("description", "");
  const auto geometry_source = sc.string_or("geometry", "nominal");
  try {
    s.lab = geometry_source == "nominal" ? geometry::nominal_laboratory()
                                         : geometry::load_laboratory(resolve(geometry_source));
  } catch (const std::exception& e) {
    sc.fail("geometry", e.what());
  }
  s.duration_s = sc.number_in_or("duration_s", 0.0, 1e7, 0.0);
  s.engine.threads = static_cast<int>(sc.integer_or("threads", 0));
  if (s.engine.threads < 0 || s.engine.threads > 1024) sc.fail("threads", "must be in [0, 1024]");

  // Materials: [[material]], at least one; names are unique.
  s.engine.materials.clear();
  for (const auto& t : root.array_of_tables("material")) {
    auto m = read_material(t);
    for (const auto& n : s.material_names)
      if (n == m.name) t.fail("name", "material '" + m.name + "' defined twice");
    s.material_names.push_back(m.name);
    s.engine.materials.push_back(m);
  }
  if (s.engine.materials.empty()) root.fail("material", "at least one [[material]] is required");
  if (s.engine.materials.size() > 65535) root.fail("material", "too many materials");

  for (const auto& t : root.array_of_tables("pair")) {
    t.allow_only({"a", "b", "e_n", "e_t", "mu_s", "mu_r", "mu_t", "beta", "surface_energy_j_m2",
                  "k_n_n_per_m"});
    PairOverride o;
    o.a = static_cast<MaterialId>(material_index(t, "a", s.material_names, -1));
    o.b = static_cast<MaterialId>(material_index(t, "b", s.material_names, -1));
    if (!t.has("a")) t.fail("a", "required key is missing");
    if (!t.has("b")) t.fail("b", "required key is missing");
    auto opt = [&](const char* k, double lo, double hi, std::optional<double>& out) {
      if (t.has(k)) out = t.number_in(k, lo, hi);
    };
    opt("e_n", 1e-6, 1, o.e_n);
    opt("e_t", 1e-6, 1, o.e_t);
    opt("mu_s", 0, 10, o.mu_s);
    opt("mu_r", 0, 10, o.mu_r);
    opt("mu_t", 0, 10, o.mu_t);
    opt("beta", 1e-6, 1, o.beta);
    opt("surface_energy_j_m2", 0, 10, o.surface_energy_j_m2);
    opt("k_n_n_per_m", 0, 1e12, o.k_n_n_per_m);
    s.engine.pair_overrides.push_back(o);
  }

  // Contact law. One table maps the keyword to the model (STYLE.md, "one table maps keywords").
  auto& c = s.engine.contact;
  if (auto t = root.sub_if("contact")) {
    t->allow_only({"law", "k_n_n_per_m", "k_t_over_k_n", "dt_factor", "dt_s",
                   "hertz_reference_speed_m_s", "hertz_tangential",
                   "hertz_tangential_damping_ratio"});
    static const std::pair<const char*, NormalLaw> laws[] = {
        {"linear", NormalLaw::linear}, {"hooke", NormalLaw::linear}, {"hertz", NormalLaw::hertz}};
    const auto law = t->string_or("law", "linear");
    bool found = false;
    for (const auto& [k, v] : laws)
      if (law == k) {
        c.law = v;
        found = true;
      }
    if (!found) t->fail("law", "unknown contact law '" + law + "' (linear, hooke, hertz)");
    c.k_n_n_per_m = t->number_in_or("k_n_n_per_m", 1e-6, 1e12, c.k_n_n_per_m);
    c.k_t_over_k_n = t->number_in_or("k_t_over_k_n", 0.0, 10.0, c.k_t_over_k_n);
    c.dt_factor = t->number_in_or("dt_factor", ContactModelDef::min_dt_factor, 1e6, c.dt_factor);
    c.dt_s = t->number_in_or("dt_s", 0.0, 1.0, c.dt_s);
    c.hertz_reference_speed_m_s =
        t->number_in_or("hertz_reference_speed_m_s", 1e-9, 1e3, c.hertz_reference_speed_m_s);
    const auto tangential = t->string_or("hertz_tangential", "mindlin");
    if (tangential == "mindlin")
      c.hertz_tangential = HertzTangential::mindlin;
    else if (tangential == "constant")
      c.hertz_tangential = HertzTangential::constant;
    else
      t->fail("hertz_tangential",
              "unknown tangential law '" + tangential + "' (mindlin, constant)");
    c.hertz_tangential_damping_ratio = t->number_in_or("hertz_tangential_damping_ratio", 0.0, 10.0,
                                                       c.hertz_tangential_damping_ratio);
  }

  // Walls from the geometry, all of one material.
  // [walls] box_min_m / box_max_m: a smaller closed box inside the chamber (test and benchmark
  // scenes); it has the six planes only, no taxels, vibrators or penetrometer.
  int wall_material = 0;
  bool custom_box = false;
  Eigen::Vector3d box_lo = s.lab.chamber.min_B, box_hi = s.lab.chamber.max_B;
  if (auto t = root.sub_if("walls")) {
    t->allow_only({"material", "box_min_m", "box_max_m"});
    wall_material = material_index(*t, "material", s.material_names, 0);
    if (t->has("box_min_m") != t->has("box_max_m"))
      t->fail(t->has("box_min_m") ? "box_max_m" : "box_min_m", "give both box_min_m and box_max_m");
    if (t->has("box_min_m")) {
      custom_box = true;
      box_lo = t->vec3("box_min_m");
      box_hi = t->vec3("box_max_m");
      for (int a = 0; a < 3; ++a)
        if (!(box_hi[a] > box_lo[a])) t->fail("box_max_m", "must be above box_min_m on every axis");
    }
  }
  s.box_min_B_m = box_lo;
  s.box_max_B_m = box_hi;
  if (custom_box) {
    const std::pair<const char*, Eigen::Vector3d> faces[] = {
        {"floor", Eigen::Vector3d::UnitZ()},      {"ceiling", -Eigen::Vector3d::UnitZ()},
        {"wall_x_min", Eigen::Vector3d::UnitX()}, {"wall_x_max", -Eigen::Vector3d::UnitX()},
        {"wall_y_min", Eigen::Vector3d::UnitY()}, {"wall_y_max", -Eigen::Vector3d::UnitY()}};
    for (const auto& [name, n] : faces) {
      PlaneWallDef w;
      w.name = name;
      w.normal_B = n;
      w.point_B = n.sum() > 0 ? box_lo : box_hi;
      w.material = static_cast<MaterialId>(wall_material);
      s.engine.planes.push_back(w);
    }
  } else {
    add_chamber_walls(s.engine, s.lab, static_cast<MaterialId>(wall_material));
  }
  if (auto t = root.sub_if("penetrometer")) {
    t->allow_only({"t_s", "extension_m"});
    // A smaller box (a region around the plate, as the replay presets cut) keeps the plate
    // when the plate lies wholly inside it across.
    if (custom_box) {
      const auto& pen = s.lab.penetrometer;
      const double r = 0.5 * pen.plate_diameter_m;
      for (int a = 0; a < 2; ++a)
        if (pen.axis_xy_B[a] - r < box_lo[a] || pen.axis_xy_B[a] + r > box_hi[a])
          t->fail("t_s",
                  "the penetrometer plate (axis at x, y = " + std::to_string(pen.axis_xy_B[0]) +
                      ", " + std::to_string(pen.axis_xy_B[1]) +
                      " m) does not fit inside [walls] box_min_m/box_max_m");
    }
    auto ts = t->numbers("t_s");
    auto ext = t->numbers("extension_m");
    if (ts.size() != ext.size() || ts.empty())
      t->fail("extension_m", "needs one value per t_s entry (" + std::to_string(ts.size()) + ")");
    for (double e : ext)
      if (e < 0 || e > s.lab.penetrometer.stroke_m)
        t->fail("extension_m", "extension outside the stroke [0, " +
                                   std::to_string(s.lab.penetrometer.stroke_m) + "] m");
    s.engine.plate.enabled = true;
    s.engine.plate.t_s = ts;
    s.engine.plate.extension_m = ext;
  }

  // [door]: the regolith stowage door (paper Fig. 1: "the door drops and the regolith comes
  // out"; ICD EVENT type 5 DOOR). The ICD gives no door geometry, so the scene gives its plane:
  // a plane wall across the whole box, parallel to a chamber wall, that holds the stowed grains
  // on its inside (normal) side until open_t_s and is gone from then on.
  if (auto t = root.sub_if("door")) {
    t->allow_only({"point_m", "normal", "open_t_s", "material"});
    const Eigen::Vector3d point = t->vec3("point_m");
    const Eigen::Vector3d normal = t->vec3("normal");
    int axis = -1, nonzero = 0;
    for (int a = 0; a < 3; ++a)
      if (normal[a] != 0.0) {
        axis = a;
        ++nonzero;
      }
    // Parallel to a chamber wall: a grain in a corner of the stowage then touches at most three
    // planes, which the engine's wall slots hold with the plate (kWallSlots).
    if (nonzero != 1 || !normal.allFinite())
      t->fail("normal", "must be along one chamber axis (+-X, +-Y or +-Z), into the stowed side");
    if (!point.allFinite() || !(point[axis] > box_lo[axis] && point[axis] < box_hi[axis]))
      t->fail("point_m", "the door plane must cross the box, strictly inside it");
    PlaneWallDef w;
    w.name = "door";
    w.point_B = point;
    w.normal_B = normal.normalized();
    w.material =
        static_cast<MaterialId>(material_index(*t, "material", s.material_names, wall_material));
    w.open_at_s = t->number_in_or("open_t_s", 0.0, 1e7, std::numeric_limits<double>::infinity());
    s.door_plane = static_cast<int>(s.engine.planes.size());
    s.engine.planes.push_back(w);
  }
  // Signed distance of r_B from the door plane, > 0 on the stowed side; +inf without a door.
  const auto door_side_m = [&s](const Eigen::Vector3d& r_B) {
    if (s.door_plane < 0) return std::numeric_limits<double>::infinity();
    const PlaneWallDef& d = s.engine.planes[std::size_t(s.door_plane)];
    return d.normal_B.dot(r_B - d.point_B);
  };

  // [[vibrator]]: the commands to one of the wall vibrators (ICD EVENT type 1 VIBRATOR: id, on,
  // freq_hz, amplitude, here in m), on a time axis; each command holds until the next.
  {
    std::vector<std::int64_t> seen;
    for (const auto& t : root.array_of_tables("vibrator")) {
      t.allow_only({"id", "t_s", "on", "freq_hz", "amplitude_m"});
      if (custom_box) t.fail("id", "no vibrators in a [walls] box_min_m/box_max_m scene");
      const std::int64_t id = t.integer("id");
      VibratorDef* vib = nullptr;
      std::string ids;
      for (auto& v : s.engine.vibrators) {
        if (v.id == id) vib = &v;
        ids += (ids.empty() ? "" : ", ") + std::to_string(v.id);
      }
      if (!vib)
        t.fail("id", "no vibrator " + std::to_string(id) + " in the geometry (ids " + ids + ")");
      for (auto k : seen)
        if (k == id)
          t.fail("id", "vibrator " + std::to_string(id) +
                           " given twice (put all its commands in one [[vibrator]])");
      seen.push_back(id);
      const auto ts = t.numbers("t_s");
      const auto on = t.booleans("on");
      const auto freq = t.numbers("freq_hz");
      const auto amp = t.numbers("amplitude_m");
      if (ts.empty()) t.fail("t_s", "needs at least one command");
      check_length(t, "on", on.size(), ts.size());
      check_length(t, "freq_hz", freq.size(), ts.size());
      check_length(t, "amplitude_m", amp.size(), ts.size());
      check_each(t, "t_s", ts, 0.0, 1e7);
      check_increasing(t, "t_s", ts);
      check_each(t, "freq_hz", freq, 0.0, kVibratorFreqMax_hz);
      check_each(t, "amplitude_m", amp, 0.0, kVibratorAmplitudeMax_m);
      for (std::size_t k = 0; k < ts.size(); ++k)
        vib->commands.push_back(VibratorCommand{ts[k], static_cast<bool>(on[k]), freq[k], amp[k]});
    }
  }

  // [gas_jet]: valve-open pulses of the gas jet (ICD EVENT type 2 GASJET: valve_open_ms, here in
  // s, and tank_pa) from the geometry's nozzle; the jet model's constants (defs.hpp
  // GasJetPulseDef, docs/twin_physics.md "Gas jet") may be given, the same for every pulse.
  if (auto t = root.sub_if("gas_jet")) {
    t->allow_only(
        {"t_s", "valve_open_s", "tank_pa", "half_angle_rad", "decay_time_s", "length_scale_m"});
    const auto ts = t->numbers("t_s");
    const auto open = t->numbers("valve_open_s");
    const auto tank = t->numbers("tank_pa");
    if (ts.empty()) t->fail("t_s", "needs at least one pulse");
    check_length(*t, "valve_open_s", open.size(), ts.size());
    check_length(*t, "tank_pa", tank.size(), ts.size());
    check_each(*t, "t_s", ts, 0.0, 1e7);
    check_increasing(*t, "t_s", ts);
    check_each(*t, "valve_open_s", open, 0.0, kValveOpenMax_s);
    check_each(*t, "tank_pa", tank, 0.0, 1e5);  // the tank is filled to 600 Pa (ICD section 5)
    for (std::size_t k = 1; k < ts.size(); ++k)
      if (ts[k - 1] + open[k - 1] > ts[k])
        t->fail("t_s", "pulse " + std::to_string(k) + " at " + num(ts[k]) +
                           " s opens before pulse " + std::to_string(k - 1) + " has closed (" +
                           num(ts[k - 1] + open[k - 1]) + " s): one valve");
    GasJetPulseDef model;
    model.nozzle_B = s.lab.gas_jet.position_B;
    model.direction_B = s.lab.gas_jet.direction_B.normalized();
    model.half_angle_rad =
        t->number_in_or("half_angle_rad", 1e-6, 1.5707963267948966 - 1e-6, model.half_angle_rad);
    model.decay_time_s = t->number_in_or("decay_time_s", 1e-9, 1e7, model.decay_time_s);
    model.length_scale_m = t->number_in_or("length_scale_m", 1e-9, 10.0, model.length_scale_m);
    for (std::size_t k = 0; k < ts.size(); ++k) {
      GasJetPulseDef p = model;
      p.t_open_s = ts[k];
      p.open_s = open[k];
      p.pressure_pa = tank[k];
      s.engine.gas_jets.push_back(p);
    }
  }

  // [[bead]]: one shot of the bead deployer each (ICD EVENT type 3 BEAD: index, speed), in the
  // order fired. The bead's size, density, muzzle and direction are the geometry's (ICD section
  // 5: 2.5 mm aluminium, 2700 kg/m^3); its surface properties are those of a [[material]],
  // "aluminium" unless the table names another.
  {
    std::vector<std::int64_t> fired;
    const double radius = 0.5 * s.lab.bead_diameter_m;
    const Eigen::Vector3d muzzle = s.lab.bead_muzzle.position_B;
    const Eigen::Vector3d dir = s.lab.bead_muzzle.direction_B.normalized();
    for (const auto& t : root.array_of_tables("bead")) {
      t.allow_only({"index", "t_s", "speed_m_s", "material"});
      const std::int64_t index = t.integer("index");
      if (index < 0 || index >= kBeadCount)
        t.fail("index", "bead " + std::to_string(index) + " outside the deployer's 0.." +
                            std::to_string(kBeadCount - 1));
      for (auto k : fired)
        if (k == index) t.fail("index", "bead " + std::to_string(index) + " fired twice");
      fired.push_back(index);
      BeadShotDef b;
      b.index = static_cast<int>(index);
      b.t_s = t.number_in("t_s", 0.0, 1e7);
      const double speed = t.number_in("speed_m_s", kBeadSpeedMin_m_s, kBeadSpeedMax_m_s);
      b.muzzle_B = muzzle;
      b.velocity_B = dir * speed;
      b.radius_m = radius;
      b.density_kg_m3 = s.lab.bead_density_kg_m3;
      if (t.has("material")) {
        b.material = static_cast<MaterialId>(material_index(t, "material", s.material_names, 0));
      } else {
        int m = -1;
        for (std::size_t i = 0; i < s.material_names.size(); ++i)
          if (s.material_names[i] == "aluminium") m = static_cast<int>(i);
        if (m < 0)
          t.fail("material",
                 "no [[material]] named \"aluminium\" for the bead: add one or name another");
        b.material = static_cast<MaterialId>(m);
      }
      if (!s.engine.beads.empty()) {
        const BeadShotDef& prev = s.engine.beads.back();
        if (!(b.t_s > prev.t_s))
          t.fail("t_s", "beads must be listed in firing order: " + num(b.t_s) +
                            " s is not after the previous bead's " + num(prev.t_s) + " s");
        // The bead before must have left the muzzle (flown a bead diameter), or the two overlap.
        const double clear_s = prev.t_s + 2.0 * radius / prev.velocity_B.norm();
        if (b.t_s < clear_s)
          t.fail("t_s", "bead " + std::to_string(index) + " at " + num(b.t_s) + " s: bead " +
                            std::to_string(prev.index) + " is still in the muzzle until " +
                            num(clear_s) + " s");
      }
      if (custom_box)
        for (int a = 0; a < 3; ++a)
          if (muzzle[a] - radius < box_lo[a] || muzzle[a] + radius > box_hi[a])
            t.fail("index", "the geometry's bead muzzle lies outside the [walls] box");
      const PlaneWallDef* door =
          s.door_plane < 0 ? nullptr : &s.engine.planes[std::size_t(s.door_plane)];
      if (door && b.t_s < door->open_at_s && door_side_m(muzzle) < radius)
        t.fail("t_s", "bead fired at " + num(b.t_s) + " s, before the door opens (" +
                          num(door->open_at_s) + " s), from a muzzle on the door's far side");
      s.engine.beads.push_back(b);
    }
  }

  // Spin: constant rpm, or a piecewise-linear series [spin.series] t_s / rpm.
  if (auto t = root.sub_if("spin")) {
    t->allow_only({"rpm", "axis", "series"});
    const Eigen::Vector3d axis = t->vec3_or("axis", s.lab.spin_axis_B);
    if (!(axis.norm() > 0)) t->fail("axis", "must not be zero");
    const Eigen::Vector3d unit = axis.normalized();
    if (t->has("rpm") && t->has("series")) t->fail("series", "give either rpm or [spin.series]");
    if (t->has("rpm")) {
      s.engine.spin = SpinStateSeries::constant_rpm(t->number_in("rpm", -100, 100), unit);
    } else if (auto ser = t->sub_if("series")) {
      // rpm about the axis, or the whole omega_BN_B vector per sample (a reconstructed spin
      // state, nutation included): omega_x_rad_s, omega_y_rad_s, omega_z_rad_s.
      ser->allow_only({"t_s", "rpm", "omega_x_rad_s", "omega_y_rad_s", "omega_z_rad_s"});
      auto ts = ser->numbers("t_s");
      for (std::size_t i = 1; i < ts.size(); ++i)
        if (!(ts[i] > ts[i - 1])) ser->fail("t_s", "times must be strictly increasing");
      const char* comp[3] = {"omega_x_rad_s", "omega_y_rad_s", "omega_z_rad_s"};
      const bool vector = ser->has(comp[0]) || ser->has(comp[1]) || ser->has(comp[2]);
      if (vector && ser->has("rpm")) ser->fail("rpm", "give either rpm or omega_*_rad_s");
      SpinStateSeries series;
      series.t_s = ts;
      if (vector) {
        std::vector<double> w[3];
        for (int a = 0; a < 3; ++a) {
          if (!ser->has(comp[a])) ser->fail(comp[a], "needs all three of omega_x/y/z_rad_s");
          w[a] = ser->numbers(comp[a]);
          if (ts.empty() || w[a].size() != ts.size())
            ser->fail(comp[a], "needs one value per t_s entry (" + std::to_string(ts.size()) + ")");
          for (double v : w[a])
            if (!std::isfinite(v) || std::abs(v) > 100.0)
              ser->fail(comp[a], "must be finite and within +-100 rad/s");
        }
        for (std::size_t i = 0; i < ts.size(); ++i)
          series.omega_BN_B_rad_s.emplace_back(w[0][i], w[1][i], w[2][i]);
      } else {
        auto rpm = ser->numbers("rpm");
        if (ts.empty() || ts.size() != rpm.size())
          ser->fail("rpm", "needs one value per t_s entry (" + std::to_string(ts.size()) + ")");
        for (double r : rpm) series.omega_BN_B_rad_s.push_back(rpm_to_rad_s(r) * unit);
      }
      s.engine.spin = series;
    }
  }

  // [field]: a uniform acceleration in B on top of the spin's field: a ground test under gravity,
  // or the uniform-field case of the benchmark (bench/twin/twin_bench.cpp --force gravity).
  if (auto t = root.sub_if("field")) {
    t->allow_only({"uniform_acceleration_m_s2"});
    const Eigen::Vector3d a = t->vec3("uniform_acceleration_m_s2");
    if (!a.allFinite() || a.norm() > 1e3)
      t->fail("uniform_acceleration_m_s2", "must be finite with |a| <= 1000 m/s^2");
    s.engine.uniform_acceleration_B_m_s2 = a;
  }

  // Fidelity knobs (docs/twin_fidelity.md).
  FidelityKnobs knobs;
  if (auto t = root.sub_if("fidelity")) {
    t->allow_only({"keep_diameter_min_m", "coarse_grain_factor", "grain_count", "stiffness_scale",
                   "tangential", "rolling", "twisting", "cohesion", "coriolis",
                   "skin_over_min_radius", "sleep", "sleep_speed_m_s", "sleep_acceleration_m_s2",
                   "wake_acceleration_m_s2", "sleep_field_change_m_s2", "sleep_after_s"});
    knobs.keep_diameter_min_m = t->number_in_or("keep_diameter_min_m", 0.0, 1.0, 0.0);
    knobs.coarse_grain_factor = t->number_in_or("coarse_grain_factor", 1.0, 100.0, 1.0);
    knobs.grain_count = t->integer_or("grain_count", 0);
    if (knobs.grain_count < 0 || knobs.grain_count > 50'000'000)
      t->fail("grain_count", "must be in [0, 5e7]");
    c.stiffness_scale = t->number_in_or("stiffness_scale", 1e-12, 1e6, c.stiffness_scale);
    c.tangential = t->boolean_or("tangential", c.tangential);
    c.rolling = t->boolean_or("rolling", c.rolling);
    c.twisting = t->boolean_or("twisting", c.twisting);
    c.cohesion = t->boolean_or("cohesion", c.cohesion);
    s.engine.coriolis = t->boolean_or("coriolis", s.engine.coriolis);
    s.engine.skin_over_min_radius =
        t->number_in_or("skin_over_min_radius", 0.0, 10.0, s.engine.skin_over_min_radius);
    // Sleeping grains (EngineDef::sleep; docs/twin_physics.md "Sleeping grains").
    SleepDef& sl = s.engine.sleep;
    sl.enabled = t->boolean_or("sleep", sl.enabled);
    sl.speed_m_s = t->number_in_or("sleep_speed_m_s", 0.0, 10.0, sl.speed_m_s);  // 0: derived
    sl.acceleration_m_s2 =
        t->number_in_or("sleep_acceleration_m_s2", 0.0, 1e3, sl.acceleration_m_s2);
    sl.wake_acceleration_m_s2 =
        t->number_in_or("wake_acceleration_m_s2", 0.0, 1e3, sl.wake_acceleration_m_s2);
    sl.after_s = t->number_in_or("sleep_after_s", 0.0, 1e3, sl.after_s);
    sl.field_change_m_s2 =
        t->number_in_or("sleep_field_change_m_s2", 0.0, 1e3, sl.field_change_m_s2);
    if (!(sl.wake_acceleration_m_s2 > sl.acceleration_m_s2))
      t->fail("wake_acceleration_m_s2", "must be above sleep_acceleration_m_s2");
    for (auto k : {"sleep_acceleration_m_s2", "wake_acceleration_m_s2", "sleep_field_change_m_s2"})
      if (t->has(k) && !(t->number(k) > 0.0)) t->fail(k, "must be > 0");
  }

  // Grains.
  {
    const Table t = root.sub("grains");
    t.allow_only({"source", "file", "offset_m", "material", "keep_velocities", "physical_count",
                  "physical_mass_kg", "velocity_rms_m_s", "seed", "region_min_m", "region_max_m",
                  "diameter_min_m", "diameter_max_m", "exponent", "sort_cell_m"});
    auto& g = s.grains;
    g.sort_cell_m = t.number_in_or("sort_cell_m", 0.0, 1.0, 0.0);
    const auto source = t.string_or("source", "gas");
    static const std::pair<const char*, GrainSource> sources[] = {
        {"gas", GrainSource::gas},
        {"checkpoint", GrainSource::checkpoint},
        {"lammps", GrainSource::lammps}};
    bool found = false;
    for (const auto& [k, v] : sources)
      if (source == k) {
        g.source = v;
        found = true;
      }
    if (!found) t.fail("source", "unknown grain source '" + source + "' (gas, checkpoint, lammps)");
    g.material = material_index(t, "material", s.material_names, 0);
    if (g.source == GrainSource::gas) {
      for (auto k : {"file", "offset_m", "keep_velocities"})
        if (t.has(k)) t.fail(k, "only for source = \"checkpoint\" or \"lammps\"");
      auto& gas = g.gas;
      gas.material = g.material;
      gas.density_kg_m3 = s.engine.materials[g.material].density_kg_m3;
      gas.sizes.diameter_min_m =
          t.number_in_or("diameter_min_m", 1e-6, 1.0, s.lab.grain_diameter_min_m);
      gas.sizes.diameter_max_m =
          t.number_in_or("diameter_max_m", 1e-6, 1.0, s.lab.grain_diameter_max_m);
      if (gas.sizes.diameter_max_m < gas.sizes.diameter_min_m)
        t.fail("diameter_max_m", "must be >= diameter_min_m");
      gas.sizes.exponent = t.number_in_or("exponent", -10, 10, s.lab.size_distribution_exponent);
      gas.physical_grain_count = t.integer_or("physical_count", gas.physical_grain_count);
      if (gas.physical_grain_count <= 0) t.fail("physical_count", "must be > 0");
      gas.physical_mass_kg = t.number_in_or("physical_mass_kg", 0.0, 1e3, 0.0);
      gas.velocity_rms_m_s = t.number_in_or("velocity_rms_m_s", 0.0, 100.0, gas.velocity_rms_m_s);
      const auto seed = t.integer_or("seed", 1);
      if (seed < 0) t.fail("seed", "must be >= 0");
      gas.seed = static_cast<std::uint64_t>(seed);
      gas.region_lo_B_m = t.vec3_or("region_min_m", box_lo);
      gas.region_hi_B_m = t.vec3_or("region_max_m", box_hi);
      for (int a = 0; a < 3; ++a) {
        if (gas.region_lo_B_m[a] < box_lo[a] - 1e-12)
          t.fail("region_min_m", "region leaves the chamber");
        if (gas.region_hi_B_m[a] > box_hi[a] + 1e-12)
          t.fail("region_max_m", "region leaves the chamber");
        if (!(gas.region_hi_B_m[a] > gas.region_lo_B_m[a]))
          t.fail("region_max_m", "must be above region_min_m on every axis");
      }
      gas.fidelity = knobs;
      if (s.door_plane >= 0) {
        // The stowed grains start on the door's inside: the region's corner nearest the door.
        const Eigen::Vector3d n = s.engine.planes[std::size_t(s.door_plane)].normal_B;
        Eigen::Vector3d nearest;
        for (int a = 0; a < 3; ++a)
          nearest[a] = n[a] > 0 ? gas.region_lo_B_m[a] : gas.region_hi_B_m[a];
        if (door_side_m(nearest) < 0.0)
          t.fail(n.sum() > 0 ? "region_min_m" : "region_max_m",
                 "the gas region (default: the box) reaches past the [door]: the stowed grains "
                 "must start on its inside (normal) side");
      }
    } else {
      for (auto k :
           {"physical_count", "physical_mass_kg", "velocity_rms_m_s", "seed", "region_min_m",
            "region_max_m", "diameter_min_m", "diameter_max_m", "exponent"})
        if (t.has(k)) t.fail(k, "only for source = \"gas\"");
      g.file = resolve(t.string("file"));
      g.offset_B_m = t.vec3_or("offset_m", Eigen::Vector3d::Zero());
      g.keep_velocities = t.boolean_or("keep_velocities", true);
    }
  }

  if (auto t = root.sub_if("output")) {
    t->allow_only({"frame_every_steps", "frame_every_s", "observables_every_steps", "velocity",
                   "omega", "taxels", "penetrometer", "energy", "checkpoint_every_steps",
                   "contact_count", "contact_network"});
    auto& o = s.output;
    o.frame_every_steps = t->integer_or("frame_every_steps", 0);
    if (o.frame_every_steps < 0) t->fail("frame_every_steps", "must be >= 0");
    o.frame_every_s = t->number_in_or("frame_every_s", 0.0, 1e7, 0.0);
    if (o.frame_every_steps > 0 && o.frame_every_s > 0)
      t->fail("frame_every_s", "give frame_every_steps or frame_every_s, not both");
    o.observables_every_steps = t->integer_or("observables_every_steps", 0);
    if (o.observables_every_steps < 0) t->fail("observables_every_steps", "must be >= 0");
    o.velocity = t->boolean_or("velocity", o.velocity);
    o.omega = t->boolean_or("omega", o.omega);
    o.taxels = t->boolean_or("taxels", o.taxels);
    o.penetrometer = t->boolean_or("penetrometer", o.penetrometer);
    o.energy = t->boolean_or("energy", o.energy);
    o.contact_count = t->boolean_or("contact_count", o.contact_count);
    o.contact_network = t->boolean_or("contact_network", o.contact_network);
    o.checkpoint_every_steps = t->integer_or("checkpoint_every_steps", 0);
    if (o.checkpoint_every_steps < 0) t->fail("checkpoint_every_steps", "must be >= 0");
  }

  try {
    validate(s.engine);
  } catch (const DefError& e) {
    throw config::ConfigError(source_name + ": " + e.what());
  }
  return s;
}

Scene load_scene(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw config::ConfigError(file.string() + ": cannot open scene file");
  std::ostringstream text;
  text << in.rdbuf();
  auto s = parse_scene(text.str(), file.string(), file.parent_path());
  s.file = file;
  return s;
}

GrainSample build_grains(const Scene& s, GeneratorReport* report) {
  const auto& g = s.grains;
  GrainSample out;
  switch (g.source) {
    case GrainSource::gas:
      return generate_gas(g.gas, report);
    case GrainSource::lammps: {
      auto d = read_lammps_data(g.file);
      out = std::move(d.grains);
      for (auto& m : out.material) {
        m += g.material;
        if (m >= static_cast<int>(s.engine.materials.size()))
          throw config::ConfigError(g.file.string() + ": atom type " + std::to_string(m + 1) +
                                    " has no material in scene " + s.name);
      }
      break;
    }
    case GrainSource::checkpoint:
      out = load_checkpoint(g.file).grains;
      for (int m : out.material)
        if (m >= static_cast<int>(s.engine.materials.size()))
          throw config::ConfigError(g.file.string() + ": material " + std::to_string(m) +
                                    " has no [[material]] in scene " + s.name);
      break;
  }
  out.translate(g.offset_B_m);
  if (!g.keep_velocities) {
    for (auto& v : out.velocity_B_m_s) v.setZero();
    for (auto& w : out.omega_B_rad_s) w.setZero();
  }
  const geometry::Box box{s.box_min_B_m, s.box_max_B_m};
  for (std::size_t i = 0; i < out.size(); ++i)
    if (!box.contains(out.position_B_m[i]))
      throw config::ConfigError(g.file.string() + ": grain id " + std::to_string(out.id[i]) +
                                " lies outside the chamber (is offset_m right?)");
  if (s.door_plane >= 0) {
    const PlaneWallDef& d = s.engine.planes[std::size_t(s.door_plane)];
    for (std::size_t i = 0; i < out.size(); ++i)
      if (!(d.normal_B.dot(out.position_B_m[i] - d.point_B) > 0.0))
        throw config::ConfigError(g.file.string() + ": grain id " + std::to_string(out.id[i]) +
                                  " lies on the far side of the scene's [door] (stowed grains "
                                  "start on its inside)");
  }
  if (g.sort_cell_m > 0.0) out.sort_spatially(g.sort_cell_m);
  return out;
}

Engine build_engine(const Scene& s, const GrainSample& g) {
  EngineDef def = s.engine;
  if (g.size() > 0) {
    def.min_radius_m = *std::min_element(g.radius_m.begin(), g.radius_m.end());
    def.max_radius_m = *std::max_element(g.radius_m.begin(), g.radius_m.end());
  }
  Engine e(def);
  e.add_grains(grain_defs_of(g));
  // The vibrator patch moves with the time step's resolution: refuse a period of few steps.
  if (g.size() > 0 || !def.beads.empty()) {
    const double dt = e.dt_s();
    for (const VibratorDef& v : def.vibrators)
      for (const VibratorCommand& c : v.commands)
        if (c.on && c.freq_hz * dt * kStepsPerVibratorPeriodMin > 1.0)
          throw config::ConfigError(s.name + ": [[vibrator]] id " + std::to_string(v.id) + " at " +
                                    num(c.freq_hz) + " Hz: a period spans " +
                                    num(1.0 / (c.freq_hz * dt)) + " time steps of " + num(dt) +
                                    " s, fewer than " + num(kStepsPerVibratorPeriodMin));
  }
  return e;
}

}  // namespace aosat::twin
