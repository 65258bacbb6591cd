// Shared by the multi-process DDS tests: comparing a daemon's product with the one a command
// makes (h5diff and h5ls of the HDF5 tools, which read every dataset and attribute).
#pragma once

#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>

namespace aosat::dds::test {

// Runs a shell command, its stdout and stderr into `out`; returns (exit status, what it wrote).
inline std::pair<int, std::string> shell_to(const std::string& cmd,
                                            const std::filesystem::path& out) {
  const int rc = std::system((cmd + " > '" + out.string() + "' 2>&1").c_str());
  std::ifstream in(out);
  return {rc, std::string(std::istreambuf_iterator<char>(in), {})};
}

// h5diff exits 0 for objects it cannot compare (other shapes, empty datasets): with -c it names
// them. Equal means exit 0 and no such object other than a dataset empty in both files (the
// object lists, with shapes, are compared separately with h5ls -r).
inline void require_h5diff_equal(const std::string& args, const std::filesystem::path& dir) {
  const auto [rc, text] = shell_to("h5diff -c " + args, dir / "h5diff.out");
  INFO("h5diff -c " << args << "\n" << text);
  CHECK(rc == 0);
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("Not comparable:", 0) != 0) continue;
    INFO(line);
    CHECK(line.find("is an empty dataset") != std::string::npos);
  }
}

// Every object's path and shape under `group`, as h5ls -r lists them.
inline std::string h5ls_objects(const std::filesystem::path& file, const std::string& group,
                                const std::filesystem::path& dir) {
  const auto [rc, text] = shell_to("h5ls -r '" + file.string() + "'" + group, dir / "h5ls.out");
  REQUIRE(rc == 0);
  return text;
}

}  // namespace aosat::dds::test
