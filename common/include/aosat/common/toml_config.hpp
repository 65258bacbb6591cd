// Reading configuration files (TOML, via toml++) with errors that name file, line and key.
// Every option is declared where it is read, with its default; unknown keys are rejected.
#pragma once

#include <Eigen/Core>
#include <initializer_list>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <toml++/toml.h>

namespace aosat::config {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// "file:line: key: message"
std::string where(const toml::node& node, std::string_view source, std::string_view key);

// Parses TOML text; a syntax error becomes a ConfigError with file, line and column.
toml::table parse(const std::string& text, const std::string& source_name);
// Reads and parses a file; a missing file is a ConfigError naming it.
toml::table parse_file(const std::string& path);

class Table {
 public:
  Table(const toml::table& table, std::string source, std::string path = "")
      : table_(&table), source_(std::move(source)), path_(std::move(path)) {}

  // Rejects keys not in the list, naming the first unknown one.
  void allow_only(std::initializer_list<std::string_view> keys) const;

  double number(std::string_view key) const;
  double number_or(std::string_view key, double fallback) const;
  std::int64_t integer(std::string_view key) const;
  std::int64_t integer_or(std::string_view key, std::int64_t fallback) const;
  bool boolean_or(std::string_view key, bool fallback) const;
  std::string string(std::string_view key) const;
  std::string string_or(std::string_view key, std::string fallback) const;
  Eigen::Vector3d vec3(std::string_view key) const;
  Eigen::Vector3d vec3_or(std::string_view key, const Eigen::Vector3d& fallback) const;
  std::vector<double> numbers(std::string_view key) const;
  std::vector<bool> booleans(std::string_view key) const;  // an array of true / false
  bool has(std::string_view key) const { return table_->contains(key); }

  // Range check with a message naming the key, its value and the bound.
  double number_in(std::string_view key, double lo, double hi) const;
  double number_in_or(std::string_view key, double lo, double hi, double fallback) const;

  Table sub(std::string_view key) const;                  // required sub-table
  std::optional<Table> sub_if(std::string_view key) const;
  std::vector<Table> array_of_tables(std::string_view key) const;  // [[key]]; empty if absent

  [[noreturn]] void fail(std::string_view key, const std::string& message) const;
  const std::string& source() const { return source_; }
  const toml::table& raw() const { return *table_; }

 private:
  const toml::node& node(std::string_view key) const;
  std::string full(std::string_view key) const;
  const toml::table* table_;
  std::string source_;
  std::string path_;
};

}  // namespace aosat::config
