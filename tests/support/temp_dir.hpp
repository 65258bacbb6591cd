// The suite's one temporary-path helper: every test that writes files writes them under a
// TempDir, which is unique per process and per instance (so `ctest -j` never collides) and is
// removed with everything in it when the TempDir goes out of scope. Set AOSAT_KEEP_TEST_FILES=1
// to keep the folders for a post-mortem (their paths are printed on stderr then).
#pragma once

#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <system_error>

namespace aosat::testing {

class TempDir {
 public:
  // `label` names the folder (a test's name, say) so a kept one is easy to find.
  explicit TempDir(const std::string& label = "test") {
    static std::atomic<unsigned> counter{0};
    std::random_device entropy;
    const std::string leaf = "aosat-" + label + "-" + std::to_string(::getpid()) + "-" +
                             std::to_string(counter++) + "-" + std::to_string(entropy() % 1000000);
    path_ = std::filesystem::temp_directory_path() / leaf;
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    if (const char* keep = std::getenv("AOSAT_KEEP_TEST_FILES"); keep && *keep && *keep != '0') {
      std::cerr << "kept test files: " << path_ << "\n";
      return;
    }
    std::error_code ignored;  // a destructor must not throw; a leftover folder is not a failure
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }
  operator const std::filesystem::path&() const { return path_; }

 private:
  std::filesystem::path path_;
};

// The folder of this test process: created on first use, removed with everything in it when the
// process exits normally. For helpers that hand out file paths (`root / name`) rather than own a
// TempDir; unique per process, so fixed file names inside it never collide under ctest -j.
inline const std::filesystem::path& process_temp_root() {
  static const TempDir root([] {
    std::ifstream comm("/proc/self/comm");  // the test binary's name, to find a kept folder
    std::string name;
    std::getline(comm, name);
    return name.empty() ? std::string("test") : name;
  }());
  return root.path();
}

}  // namespace aosat::testing
