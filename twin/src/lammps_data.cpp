#include "aosat/twin/lammps_data.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <sstream>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace aosat::twin {
namespace {

std::string_view strip(std::string_view s) {
  if (auto hash = s.find('#'); hash != std::string_view::npos) s = s.substr(0, hash);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    std::size_t j = i;
    while (j < s.size() && !std::isspace(static_cast<unsigned char>(s[j]))) ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

class Parser {
 public:
  Parser(const std::string& text, std::string source) : text_(text), source_(std::move(source)) {}

  bool next(std::string_view& raw) {
    if (pos_ >= text_.size()) return false;
    auto end = text_.find('\n', pos_);
    if (end == std::string::npos) end = text_.size();
    raw = std::string_view(text_).substr(pos_, end - pos_);
    if (!raw.empty() && raw.back() == '\r') raw.remove_suffix(1);
    pos_ = end + 1;
    ++line_;
    return true;
  }

  [[noreturn]] void fail(const std::string& message) const {
    throw LammpsDataError(source_ + ":" + std::to_string(line_) + ": " + message);
  }

  double number(std::string_view token, const char* what) const {
    double v = 0;
    auto [p, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec != std::errc() || p != token.data() + token.size() || !std::isfinite(v))
      fail(std::string("expected a number for ") + what + ", got '" + std::string(token) + "'");
    return v;
  }

  std::int64_t integer(std::string_view token, const char* what) const {
    std::int64_t v = 0;
    auto [p, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec != std::errc() || p != token.data() + token.size())
      fail(std::string("expected an integer for ") + what + ", got '" + std::string(token) + "'");
    return v;
  }

  int line() const { return line_; }

 private:
  const std::string& text_;
  std::string source_;
  std::size_t pos_ = 0;
  int line_ = 0;
};

bool is_section_header(std::string_view s) {
  static const char* names[] = {"Atoms",      "Velocities", "Masses",    "Bonds",
                                "Angles",     "Dihedrals",  "Impropers", "Pair Coeffs",
                                "Ellipsoids", "Lines",      "Triangles", "Bodies"};
  for (const char* n : names) {
    std::string_view name(n);
    if (s.substr(0, name.size()) == name &&
        (s.size() == name.size() || std::isspace(static_cast<unsigned char>(s[name.size()]))))
      return true;
  }
  return false;
}

}  // namespace

LammpsData parse_lammps_data(const std::string& text, const std::string& source_name) {
  Parser p(text, source_name);
  LammpsData out;
  std::string_view raw;
  if (!p.next(raw)) p.fail("empty file (a LAMMPS data file starts with a title line)");

  std::int64_t natoms = -1;
  bool box[3] = {false, false, false};
  std::string_view section;
  // Header: "N atoms", "T atom types", "lo hi xlo xhi", ...; it ends at the first section keyword.
  while (p.next(raw)) {
    auto s = strip(raw);
    if (s.empty()) continue;
    if (is_section_header(s)) {
      section = s;
      break;
    }
    auto t = split(s);
    if (t.size() == 2 && t[1] == "atoms") {
      natoms = p.integer(t[0], "the atom count");
      if (natoms < 0 || natoms > 100'000'000) p.fail("atom count out of range");
    } else if (t.size() == 3 && t[1] == "atom" && t[2] == "types") {
      out.atom_types = static_cast<int>(p.integer(t[0], "the atom type count"));
      if (out.atom_types < 1 || out.atom_types > 1000) p.fail("atom type count out of range");
    } else if (t.size() == 4 && (t[2] == "xlo" || t[2] == "ylo" || t[2] == "zlo")) {
      const int axis = t[2][0] - 'x';
      const char hi[] = {t[2][0], 'h', 'i', 0};
      if (t[3] != hi)
        p.fail("expected '" + std::string(hi) + "' after '" + std::string(t[2]) + "'");
      out.box_lo_m[axis] = p.number(t[0], "the box lower bound");
      out.box_hi_m[axis] = p.number(t[1], "the box upper bound");
      if (!(out.box_hi_m[axis] > out.box_lo_m[axis]))
        p.fail("box upper bound not above lower bound");
      box[axis] = true;
    } else if (t.size() == 6 && t[3] == "xy") {
      p.fail("triclinic boxes are not supported (the chamber is a rectangular box)");
    } else if (t.size() >= 2 && (t[1] == "bonds" || t[1] == "angles" || t[1] == "dihedrals" ||
                                 t[1] == "impropers" || t[1] == "extra" || t[1] == "ellipsoids" ||
                                 t[1] == "lines" || t[1] == "triangles" || t[1] == "bodies")) {
      if (p.integer(t[0], "a topology count") != 0)
        p.fail("'" + std::string(s) + "': only atom_style sphere files without topology are read");
    } else if (t.size() >= 3 && t[2] == "types") {
      // "0 bond types" and the like: harmless when zero
      if (p.integer(t[0], "a type count") != 0)
        p.fail("'" + std::string(s) + "': only atom_style sphere files without topology are read");
    } else {
      p.fail("unrecognised header line '" + std::string(s) + "'");
    }
  }
  if (natoms < 0) p.fail("no 'N atoms' line before the first section");
  for (int a = 0; a < 3; ++a)
    if (!box[a])
      p.fail(std::string("header lacks the '") + char('x' + a) + "lo " + char('x' + a) +
             "hi' line");

  std::vector<bool> have_atoms;
  std::unordered_map<std::int64_t, std::size_t> index_of;
  bool atoms_done = false;
  GrainSample& g = out.grains;
  g.reserve(static_cast<std::size_t>(natoms));
  while (!section.empty()) {
    auto words = split(section);
    const bool atoms = words[0] == "Atoms";
    const bool velocities = words[0] == "Velocities";
    if (atoms) {
      // "Atoms # sphere": the style hint, if given, must be sphere
      auto hash = std::string_view(raw).find('#');
      if (hash != std::string_view::npos) {
        auto style = strip(std::string_view(raw).substr(hash + 1));
        if (!style.empty() && style != "sphere")
          p.fail("atom style '" + std::string(style) + "' is not sphere");
      }
      if (atoms_done) p.fail("second Atoms section");
    } else if (velocities) {
      if (!atoms_done) p.fail("Velocities section before the Atoms section");
    } else {
      p.fail("section '" + std::string(section) +
             "' is not supported (sphere files have Atoms and "
             "Velocities only)");
    }
    std::int64_t count = 0;
    section = {};
    while (p.next(raw)) {
      auto s = strip(raw);
      if (s.empty()) continue;
      if (is_section_header(s)) {
        section = s;
        break;
      }
      auto t = split(s);
      if (atoms) {
        if (t.size() != 7 && t.size() != 10)
          p.fail(
              "Atoms line needs 7 or 10 fields (id type diameter density x y z [ix iy iz]), got " +
              std::to_string(t.size()));
        const auto id = p.integer(t[0], "the atom id");
        const auto type = p.integer(t[1], "the atom type");
        const double d = p.number(t[2], "the diameter");
        const double rho = p.number(t[3], "the density");
        if (type < 1 || type > out.atom_types)
          p.fail("atom type " + std::to_string(type) + " outside 1.." +
                 std::to_string(out.atom_types));
        if (!(d > 0)) p.fail("diameter must be positive (point particles are not grains)");
        if (!(rho > 0)) p.fail("density must be positive");
        Eigen::Vector3d r(p.number(t[4], "x"), p.number(t[5], "y"), p.number(t[6], "z"));
        if (t.size() == 10)
          for (int k = 7; k < 10; ++k)
            if (p.integer(t[k], "an image flag") != 0)
              p.fail("non-zero image flag: the chamber has no periodic boundary");
        if (!index_of.emplace(id, g.size()).second)
          p.fail("duplicate atom id " + std::to_string(id));
        g.push(id, static_cast<int>(type - 1), d / 2, rho, r, Eigen::Vector3d::Zero());
      } else {
        if (t.size() != 7)
          p.fail("Velocities line needs 7 fields (id vx vy vz wx wy wz), got " +
                 std::to_string(t.size()));
        const auto id = p.integer(t[0], "the atom id");
        auto it = index_of.find(id);
        if (it == index_of.end()) p.fail("velocity for unknown atom id " + std::to_string(id));
        g.velocity_B_m_s[it->second] = {p.number(t[1], "vx"), p.number(t[2], "vy"),
                                        p.number(t[3], "vz")};
        g.omega_B_rad_s[it->second] = {p.number(t[4], "wx"), p.number(t[5], "wy"),
                                       p.number(t[6], "wz")};
      }
      ++count;
    }
    if (count != natoms)
      p.fail(std::string(atoms ? "Atoms" : "Velocities") + " section has " + std::to_string(count) +
             " lines, the header says " + std::to_string(natoms) + " atoms");
    if (atoms) atoms_done = true;
    if (velocities) out.has_velocities = true;
  }
  if (!atoms_done) p.fail("no Atoms section");

  // Sort by id so that the order does not depend on how LAMMPS ranks wrote the file.
  std::vector<std::size_t> order(g.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return g.id[a] < g.id[b]; });
  GrainSample sorted;
  sorted.reserve(g.size());
  for (auto i : order)
    sorted.push(g.id[i], g.material[i], g.radius_m[i], g.density_kg_m3[i], g.position_B_m[i],
                g.velocity_B_m_s[i], g.omega_B_rad_s[i]);
  out.grains = std::move(sorted);
  return out;
}

LammpsData read_lammps_data(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw LammpsDataError(file.string() + ": cannot open LAMMPS data file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_lammps_data(text.str(), file.string());
}

void write_lammps_data(const std::filesystem::path& file, const GrainSample& g,
                       const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, int atom_types) {
  std::ofstream out(file, std::ios::binary);
  if (!out) throw LammpsDataError(file.string() + ": cannot create LAMMPS data file");
  char buf[512];
  out << "LAMMPS data file written by aosat twin (atom_style sphere)\n\n";
  out << g.size() << " atoms\n" << atom_types << " atom types\n\n";
  for (int a = 0; a < 3; ++a) {
    std::snprintf(buf, sizeof buf, "%.17g %.17g %clo %chi\n", lo[a], hi[a], 'x' + a, 'x' + a);
    out << buf;
  }
  out << "\nAtoms # sphere\n\n";
  for (std::size_t i = 0; i < g.size(); ++i) {
    const auto& r = g.position_B_m[i];
    std::snprintf(buf, sizeof buf, "%lld %d %.17g %.17g %.17g %.17g %.17g\n",
                  static_cast<long long>(g.id[i]), g.material[i] + 1, 2 * g.radius_m[i],
                  g.density_kg_m3[i], r.x(), r.y(), r.z());
    out << buf;
  }
  out << "\nVelocities\n\n";
  for (std::size_t i = 0; i < g.size(); ++i) {
    const auto& v = g.velocity_B_m_s[i];
    const auto& w = g.omega_B_rad_s[i];
    std::snprintf(buf, sizeof buf, "%lld %.17g %.17g %.17g %.17g %.17g %.17g\n",
                  static_cast<long long>(g.id[i]), v.x(), v.y(), v.z(), w.x(), w.y(), w.z());
    out << buf;
  }
  if (!out) throw LammpsDataError(file.string() + ": write failed");
}

}  // namespace aosat::twin
