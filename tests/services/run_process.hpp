// Running the built `aosat` executable from tests: synchronously with captured output, or in
// the background with stderr to a file (for the kill test).
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "temp_dir.hpp"

namespace aosat::testing {

struct Result {
  int exit_code = -1;  // -1: killed by a signal
  std::string out;
  std::string err;
};

inline std::filesystem::path scratch_dir(const std::string& name) {
  const auto d = aosat::testing::process_temp_root() /
                 ("aosat-cli-test-" + std::to_string(::getpid()) + "-" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Starts argv[0] with stdout and stderr redirected to files; returns the child's pid.
inline pid_t spawn(const std::vector<std::string>& argv, const std::filesystem::path& out_file,
                   const std::filesystem::path& err_file) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int out = ::open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(out, 1);
    ::dup2(err, 2);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  return pid;
}

inline int wait_exit(pid_t pid) {
  int status = 0;
  if (::waitpid(pid, &status, 0) != pid) return -2;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline Result run(const std::vector<std::string>& argv, const std::filesystem::path& dir) {
  static int n = 0;
  const auto out = dir / ("run" + std::to_string(n) + ".out");
  const auto err = dir / ("run" + std::to_string(n++) + ".err");
  Result r;
  r.exit_code = wait_exit(spawn(argv, out, err));
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

}  // namespace aosat::testing
