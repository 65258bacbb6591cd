#include "aosat/common/toml_config.hpp"

#include <fstream>
#include <sstream>

namespace aosat::config {

std::string where(const toml::node& node, std::string_view source, std::string_view key) {
  std::ostringstream s;
  s << source;
  const auto& region = node.source();
  if (region.begin.line > 0) s << ":" << region.begin.line;
  s << ": " << key;
  return s.str();
}

toml::table parse(const std::string& text, const std::string& source_name) {
  try {
    return toml::parse(text, source_name);
  } catch (const toml::parse_error& e) {
    std::ostringstream s;
    s << source_name << ":" << e.source().begin.line << ":" << e.source().begin.column
      << ": TOML syntax error: " << e.description();
    throw ConfigError(s.str());
  }
}

toml::table parse_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open configuration file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse(text.str(), path);
}

std::string Table::full(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

void Table::fail(std::string_view key, const std::string& message) const {
  const toml::node* n = table_->get(key);
  throw ConfigError(where(n ? *n : static_cast<const toml::node&>(*table_), source_, full(key)) +
                    ": " + message);
}

const toml::node& Table::node(std::string_view key) const {
  const toml::node* n = table_->get(key);
  if (!n) fail(key, "required key is missing");
  return *n;
}

void Table::allow_only(std::initializer_list<std::string_view> keys) const {
  for (const auto& [k, v] : *table_) {
    bool known = false;
    for (auto allowed : keys) known = known || (k.str() == allowed);
    if (!known) {
      throw ConfigError(where(v, source_, full(k.str())) + ": unknown key");
    }
  }
}

double Table::number(std::string_view key) const {
  const auto& n = node(key);
  if (auto v = n.value<double>()) return *v;
  fail(key, "expected a number");
}
double Table::number_or(std::string_view key, double fallback) const {
  return has(key) ? number(key) : fallback;
}
std::int64_t Table::integer(std::string_view key) const {
  const auto& n = node(key);
  if (!n.is_integer()) fail(key, "expected an integer");
  return *n.value<std::int64_t>();
}
std::int64_t Table::integer_or(std::string_view key, std::int64_t fallback) const {
  return has(key) ? integer(key) : fallback;
}
bool Table::boolean_or(std::string_view key, bool fallback) const {
  if (!has(key)) return fallback;
  const auto& n = node(key);
  if (!n.is_boolean()) fail(key, "expected true or false");
  return *n.value<bool>();
}
std::string Table::string(std::string_view key) const {
  const auto& n = node(key);
  if (!n.is_string()) fail(key, "expected a string");
  return *n.value<std::string>();
}
std::string Table::string_or(std::string_view key, std::string fallback) const {
  return has(key) ? string(key) : fallback;
}
std::vector<double> Table::numbers(std::string_view key) const {
  const auto* arr = node(key).as_array();
  if (!arr) fail(key, "expected an array of numbers");
  std::vector<double> out;
  for (const auto& e : *arr) {
    auto v = e.value<double>();
    if (!v) fail(key, "expected an array of numbers");
    out.push_back(*v);
  }
  return out;
}
std::vector<bool> Table::booleans(std::string_view key) const {
  const auto* arr = node(key).as_array();
  if (!arr) fail(key, "expected an array of true / false");
  std::vector<bool> out;
  for (const auto& e : *arr) {
    if (!e.is_boolean()) fail(key, "expected an array of true / false");
    out.push_back(*e.value<bool>());
  }
  return out;
}
Eigen::Vector3d Table::vec3(std::string_view key) const {
  auto v = numbers(key);
  if (v.size() != 3) fail(key, "expected 3 numbers, got " + std::to_string(v.size()));
  return {v[0], v[1], v[2]};
}
Eigen::Vector3d Table::vec3_or(std::string_view key, const Eigen::Vector3d& fallback) const {
  return has(key) ? vec3(key) : fallback;
}
double Table::number_in(std::string_view key, double lo, double hi) const {
  double v = number(key);
  if (!(v >= lo && v <= hi)) {
    std::ostringstream s;
    s << "value " << v << " outside [" << lo << ", " << hi << "]";
    fail(key, s.str());
  }
  return v;
}
double Table::number_in_or(std::string_view key, double lo, double hi, double fallback) const {
  return has(key) ? number_in(key, lo, hi) : fallback;
}
Table Table::sub(std::string_view key) const {
  const auto* t = node(key).as_table();
  if (!t) fail(key, "expected a table");
  return Table(*t, source_, full(key));
}
std::optional<Table> Table::sub_if(std::string_view key) const {
  if (!has(key)) return std::nullopt;
  return sub(key);
}
std::vector<Table> Table::array_of_tables(std::string_view key) const {
  std::vector<Table> out;
  if (!has(key)) return out;
  const auto* arr = node(key).as_array();
  if (!arr) fail(key, "expected an array of tables ([[" + std::string(key) + "]])");
  for (const auto& e : *arr) {
    const auto* t = e.as_table();
    if (!t) fail(key, "expected an array of tables");
    out.emplace_back(*t, source_, full(key));
  }
  return out;
}

}  // namespace aosat::config
