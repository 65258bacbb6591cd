// What both Debian package tests need: a shell command's status and output, a file's text, and
// the package of this build tree, made once per test process by `cpack -G DEB` into a TempDir
// (cpack of the stripped binaries is the slow part of either test).
#pragma once

#include <sys/wait.h>

#include <array>
#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "temp_dir.hpp"

namespace aosat::testing {

struct Result {
  int rc = -1;
  std::string out;  // stdout and stderr together
};

// Catch2's console reporter takes a tab in a message as a wrap indent and aborts when it lies past
// the line width: messages from other programs' output have theirs made spaces.
inline std::string without_tabs(std::string s) {
  for (char& c : s)
    if (c == '\t') c = ' ';
  return s;
}

inline Result run(const std::string& command) {
  Result r;
  FILE* p = ::popen((command + " 2>&1").c_str(), "r");
  REQUIRE(p != nullptr);
  std::array<char, 4096> buf{};
  while (std::size_t n = std::fread(buf.data(), 1, buf.size(), p)) r.out.append(buf.data(), n);
  const int status = ::pclose(p);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = without_tabs(std::move(r.out));
  return r;
}

inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Package {
  TempDir dir{"deb"};
  std::filesystem::path deb;  // empty when cpack failed (cpack_log says why)
  std::string cpack_log;
  Package() {
    const Result r = run(std::string("'") + AOSAT_CPACK + "' -G DEB --config '" + AOSAT_BINARY_DIR +
                         "/CPackConfig.cmake' -B '" + dir.path().string() + "'");
    cpack_log = r.out;
    for (const auto& e : std::filesystem::directory_iterator(dir.path()))
      if (e.path().extension() == ".deb") deb = e.path();
  }
};

inline const Package& package() {
  static const Package p;
  return p;
}

}  // namespace aosat::testing
