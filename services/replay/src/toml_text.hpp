// Numbers written into the scene texts the replay builds (private): TOML reads back the same
// double.
#pragma once

#include <Eigen/Core>
#include <iomanip>
#include <sstream>
#include <string>
#include <vector>

namespace aosat::replay::toml_text {

inline std::string num(double v) {
  std::ostringstream os;
  os << std::setprecision(17) << v;
  std::string s = os.str();
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

inline std::string array(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v[i]);
  return s + "]";
}

inline std::string vec3(const Eigen::Vector3d& v) {
  return "[" + num(v.x()) + ", " + num(v.y()) + ", " + num(v.z()) + "]";
}

}  // namespace aosat::replay::toml_text
