// Replay settings and materials files (replay_config.hpp).
#include "replay_config.hpp"

#include <fstream>
#include <set>
#include <sstream>

#include "aosat/common/toml_config.hpp"
#include "aosat/replay/replay.hpp"

namespace aosat::embedded {
extern const char* const replay_toml;
}

namespace aosat::replay {
namespace {

// The [[material]] tables of a TOML text, written back as TOML (the scene parser checks them).
std::string materials_text(const config::Table& root, const std::string& source) {
  std::set<std::string> names;
  std::ostringstream os;
  for (const auto& m : root.array_of_tables("material")) {
    const std::string name = m.string("name");
    names.insert(name);
    os << "[[material]]\n";
    os << m.raw() << "\n";
    os << "\n";
  }
  for (const char* need : {"regolith", "wall"})
    if (!names.count(need))
      throw ReplayError(source + ": needs a [[material]] named \"" + need + "\"");
  return os.str();
}

}  // namespace

ReplayConfig load_replay_config() {
  const std::string source = "configs/replay.toml (embedded)";
  const toml::table doc = config::parse(embedded::replay_toml, source);
  const config::Table root(doc, source);
  ReplayConfig c;
  const auto sensors = root.sub("sensors");
  c.pen_force_sigma_n = sensors.number_in("pen_force_sigma_n", 0.0, 1e3);
  c.pen_position_sigma_m = sensors.number_in("pen_position_sigma_m", 0.0, 1.0);
  c.bed_height_sigma_m = sensors.number_in("bed_height_sigma_m", 0.0, 1.0);
  const auto drive = root.sub("drive");
  c.drive_step_s = drive.number_in("drive_step_s", 1e-3, 100.0);
  c.drive_gap_s = drive.number_in("gap_s", 1e-3, 100.0);
  c.spin_step_s = drive.number_in("spin_step_s", 1e-3, 100.0);
  c.surface_cell_m = root.sub("bed").number_in("surface_cell_m", 1e-4, 0.2);
  c.scatter_pool_s = root.sub("ensemble").number_in("scatter_pool_s", 0.0, 1e3);
  c.default_materials = materials_text(root, source);
  return c;
}

std::string read_materials_file(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw ReplayError(file.string() + ": cannot read the materials file");
  std::ostringstream text;
  text << in.rdbuf();
  try {
    const toml::table doc = config::parse(text.str(), file.string());
    const config::Table root(doc, file.string());
    root.allow_only({"material"});
    return materials_text(root, file.string());
  } catch (const config::ConfigError& e) {
    throw ReplayError(e.what());
  }
}

}  // namespace aosat::replay
