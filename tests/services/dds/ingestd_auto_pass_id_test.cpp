// aosat-ingestd with pass_id = "auto" (docs/deploy.md "One pass after another"): a run killed
// mid-pass is resumed by the next run under the same pass id and raw archive; once a pass has
// ended the next run is a new pass with a later id and its own raw archive; a config whose names
// lack {pass_id} is refused naming the key.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <thread>

#include "dds_test_util.hpp"
#include "process_util.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace aosat::dds::test;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

const std::string kBin = AOSAT_BINARY_DIR;
const std::string kAosat = kBin + "/services/aosat/aosat";
const std::string kIngestd = kBin + "/services/ingestd/aosat-ingestd";

bool wait_until(const std::function<bool()>& done, std::chrono::seconds timeout) {
  for (const auto end = Clock::now() + timeout; Clock::now() < end;) {
    if (done()) return true;
    std::this_thread::sleep_for(50ms);
  }
  return false;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Opens the FIFO for writing once ingestd reads it (not inherited by later children).
int open_fifo(const fs::path& fifo) {
  int fd = -1;
  wait_until(
      [&] {
        fd = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
        return fd >= 0;
      },
      60s);
  if (fd >= 0) ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  return fd;
}

}  // namespace

TEST_CASE(
    "ingestd pass_id auto: a killed pass resumes under its id, an ended one is followed by a new "
    "pass with its own raw archive") {
  std::signal(SIGPIPE, SIG_IGN);
  aosat::testing::TempDir dir("ingestd-auto-pass");
  const fs::path d = dir.path();
  Child emulate(
      {kAosat, "emulate", "--out", (d / "pass.cadu").string(), "--duration", "10", "--quiet"},
      (d / "emulate.out").string(), (d / "emulate.err").string());
  REQUIRE(emulate.wait(120s) == 0);
  std::ifstream in(d / "pass.cadu", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  REQUIRE(bytes.size() > 100000);

  std::string xml = read_text(std::string(AOSAT_SOURCE_DIR) + "/deploy/cyclonedds-loopback.xml");
  const auto at = xml.find("<Discovery>");
  REQUIRE(at != std::string::npos);
  xml.insert(at + 11, "<Tag>aosat-auto-pass-" + std::to_string(::getpid()) + "</Tag>");
  std::ofstream(d / "cyclonedds.xml") << xml;
  const auto config = [&](const std::string& file, const fs::path& source,
                          const std::string& pass_name) {
    std::ofstream(d / file) << "[ingestd]\nsource = \"" << source.string()
                            << "\"\npass_id = \"auto\"\npass_name = \"" << pass_name
                            << "\"\nraw_archive = \"raw/P-{pass_id}.cadu\"\n"
                            << "stats_period_ms = 100\n[health]\nperiod_ms = 200\n"
                            << "[dds]\ndomain_id = " << private_domain_id()
                            << "\ncyclone_config = \"" << (d / "cyclonedds.xml").string() << "\"\n";
  };
  REQUIRE(::mkfifo((d / "link").c_str(), 0600) == 0);
  config("fifo.toml", d / "link", "P-{pass_id}");
  config("file.toml", d / "pass.cadu", "P-{pass_id}");
  const fs::path state = d / "raw/ingestd.pass";

  // Run 1: half the pass, then SIGKILL.
  std::uint32_t first = 0;
  {
    Child run1({kIngestd, (d / "fifo.toml").string()}, (d / "run1.out").string(),
               (d / "run1.err").string());
    const int fd = open_fifo(d / "link");
    INFO("run 1: " << run1.err());
    REQUIRE(fd >= 0);
    const std::size_t half = bytes.size() / 2;
    for (std::size_t done = 0; done < half;) {
      const ssize_t n = ::write(fd, bytes.data() + done, half - done);
      REQUIRE(n > 0);
      done += static_cast<std::size_t>(n);
    }
    std::string how;
    REQUIRE(wait_until(
        [&] {
          std::ifstream(state) >> first >> how;
          return first != 0 && how == "open";
        },
        30s));
    const fs::path raw = d / "raw" / ("P-" + std::to_string(first) + ".cadu");
    REQUIRE(wait_until([&] { return fs::exists(raw) && fs::file_size(raw) >= half; }, 30s));
    run1.kill_now();
    ::close(fd);
  }
  const auto now_s = static_cast<std::uint32_t>(::time(nullptr));
  CHECK(first <= now_s);
  CHECK(first > now_s - 600);  // the UTC second the pass began

  // Run 2: the same pass resumed from its raw archive; the stream then ends: the pass has ended.
  {
    Child run2({kIngestd, (d / "fifo.toml").string()}, (d / "run2.out").string(),
               (d / "run2.err").string());
    const int fd = open_fifo(d / "link");
    INFO("run 2: " << run2.err());
    REQUIRE(fd >= 0);
    ::close(fd);
    REQUIRE(
        wait_until([&] { return read_text(state) == std::to_string(first) + " ended\n"; }, 30s));
    run2.signal(SIGTERM);
    CHECK(run2.wait(30s) == 0);
    const std::string log = run2.err();
    CHECK(log.find("up: pass " + std::to_string(first) + " (P-" + std::to_string(first)) !=
          std::string::npos);
    CHECK(log.find("resuming pass P-" + std::to_string(first)) != std::string::npos);
  }

  // Run 3: a new pass, a later id, its own raw archive holding the whole stream.
  {
    Child run3({kIngestd, (d / "file.toml").string()}, (d / "run3.out").string(),
               (d / "run3.err").string());
    std::uint32_t third = 0;
    std::string how;
    INFO("run 3: " << run3.err());
    REQUIRE(wait_until(
        [&] {
          std::ifstream(state) >> third >> how;
          return third != first && how == "ended";
        },
        60s));
    run3.signal(SIGTERM);
    CHECK(run3.wait(30s) == 0);
    CHECK(third > first);
    const fs::path raw = d / "raw" / ("P-" + std::to_string(third) + ".cadu");
    REQUIRE(fs::exists(raw));
    CHECK(fs::file_size(raw) == bytes.size());
    CHECK(run3.err().find("resuming") == std::string::npos);
  }

  // Without {pass_id} in the names every pass would resume the last one: refused.
  config("bad.toml", d / "pass.cadu", "FIXED-NAME");
  Child bad({kIngestd, (d / "bad.toml").string()}, (d / "bad.out").string(),
            (d / "bad.err").string());
  CHECK(bad.wait(30s) == 2);
  CHECK(bad.err().find("pass_name") != std::string::npos);
  CHECK(bad.err().find("{pass_id}") != std::string::npos);
}
