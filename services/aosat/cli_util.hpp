// Shared helpers of the `aosat` subcommands: option values and one-line errors.
// Exit codes (commands.hpp): 0 ok, 1 failure (unreadable input, I/O), 2 bad usage.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>

namespace aosat::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

// "aosat ingest: <message>" plus a pointer to --help; returns kExitUsage.
inline int usage_error(const std::string& command, const std::string& message) {
  std::cerr << "aosat " << command << ": " << message << "\n(run 'aosat " << command
            << " --help' for usage)\n";
  return kExitUsage;
}

// "aosat ingest: <message>"; returns kExitFailure.
inline int failure(const std::string& command, const std::string& message) {
  std::cerr << "aosat " << command << ": " << message << "\n";
  return kExitFailure;
}

inline std::optional<std::int64_t> parse_int(const std::string& s) {
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (*end != '\0') return std::nullopt;
  return v;
}

inline std::optional<double> parse_double(const std::string& s) {
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (*end != '\0' || !std::isfinite(v)) return std::nullopt;
  return v;
}

// The twin's bed library (replay, rehearsal): $AOSAT_BED_LIBRARY, else the user's cache.
inline std::filesystem::path default_bed_library() {
  if (const char* e = std::getenv("AOSAT_BED_LIBRARY"); e && *e) return e;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
    return std::filesystem::path(x) / "aosat" / "beds";
  if (const char* h = std::getenv("HOME"); h && *h)
    return std::filesystem::path(h) / ".cache" / "aosat" / "beds";
  return "aosat-beds";
}

// Walks argv[1..]: `next_value()` returns the value of an option or nullopt at the end.
class Args {
 public:
  Args(int argc, char** argv) : argc_(argc), argv_(argv) {}
  bool more() const { return i_ < argc_; }
  std::string next() { return argv_[i_++]; }
  std::optional<std::string> value() {
    if (i_ >= argc_) return std::nullopt;
    return std::string(argv_[i_++]);
  }

 private:
  int argc_;
  char** argv_;
  int i_ = 1;
};

}  // namespace aosat::cli
