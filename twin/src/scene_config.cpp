#include "aosat/twin/scene_config.hpp"

#include <fstream>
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

}  // namespace

Scene parse_scene(const std::string& text, const std::string& source_name,
                  const std::filesystem::path& base_dir) {
  const toml::table root_table = config::parse(text, source_name);
  const Table root(root_table, source_name);
  root.allow_only({"scene", "material", "pair", "contact", "walls", "penetrometer", "spin",
                   "grains", "fidelity", "output"});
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
    t->allow_only(
        {"law", "k_n_n_per_m", "k_t_over_k_n", "dt_factor", "dt_s", "hertz_reference_speed_m_s"});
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
    if (custom_box) t->fail("t_s", "no penetrometer in a [walls] box_min_m/box_max_m scene");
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
      ser->allow_only({"t_s", "rpm"});
      auto ts = ser->numbers("t_s");
      auto rpm = ser->numbers("rpm");
      if (ts.empty() || ts.size() != rpm.size())
        ser->fail("rpm", "needs one value per t_s entry (" + std::to_string(ts.size()) + ")");
      for (std::size_t i = 1; i < ts.size(); ++i)
        if (!(ts[i] > ts[i - 1])) ser->fail("t_s", "times must be strictly increasing");
      SpinStateSeries series;
      series.t_s = ts;
      for (double r : rpm) series.omega_BN_B_rad_s.push_back(rpm_to_rad_s(r) * unit);
      s.engine.spin = series;
    }
  }

  // Fidelity knobs (docs/twin_fidelity.md).
  FidelityKnobs knobs;
  if (auto t = root.sub_if("fidelity")) {
    t->allow_only({"keep_diameter_min_m", "coarse_grain_factor", "grain_count", "stiffness_scale",
                   "tangential", "rolling", "twisting", "cohesion", "coriolis",
                   "skin_over_min_radius"});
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
  }

  // Grains.
  {
    const Table t = root.sub("grains");
    t.allow_only({"source", "file", "offset_m", "material", "keep_velocities", "physical_count",
                  "physical_mass_kg", "velocity_rms_m_s", "seed", "region_min_m", "region_max_m",
                  "diameter_min_m", "diameter_max_m", "exponent"});
    auto& g = s.grains;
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
  return e;
}

}  // namespace aosat::twin
