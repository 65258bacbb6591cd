// aosat-archiverd with no pass_id configured and two passes on its domain at once (an ingestd of
// the next pass started while the last one is still archived): the archiver keeps to the first
// pass whose data arrive, refuses the other's with one logged line naming both passes, and the
// product is the first pass alone, equal in every stream's sample count and the images to
// `aosat ingest` of that pass's bytes. Before, the two passes' samples mixed in one product and
// the archiver failed ("cannot create dataset"). The first pass is fed through a FIFO held open
// until the refusal is logged, so the second pass's data surely arrive while the first is archived.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>

#include "aosat/products/pass_product.hpp"
#include "dds_test_util.hpp"
#include "process_util.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace aosat;
using namespace aosat::dds::test;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

const std::string kBin = AOSAT_BINARY_DIR;
const std::string kAosat = kBin + "/services/aosat/aosat";
const std::string kIngestd = kBin + "/services/ingestd/aosat-ingestd";
const std::string kArchiverd = kBin + "/services/archiverd/aosat-archiverd";

bool wait_for_text(const Child& c, const std::string& text, std::chrono::seconds timeout) {
  const auto end = Clock::now() + timeout;
  while (Clock::now() < end) {
    if (c.err().find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(50ms);
  }
  return false;
}

std::map<std::string, std::size_t> samples_by_stream(const products::ProductSummary& s) {
  std::map<std::string, std::size_t> m;
  for (const auto& st : s.streams) m[st.name] = st.samples;
  return m;
}

}  // namespace

TEST_CASE(
    "archiverd with two passes on its domain keeps the first, refuses the second's data and logs "
    "it") {
  std::signal(SIGPIPE, SIG_IGN);  // a write to the FIFO of a dead ingestd fails, never kills us
  aosat::testing::TempDir dir("archiverd-two-passes");
  const fs::path d = dir.path();
  Child emulate1(
      {kAosat, "emulate", "--out", (d / "pass1.cadu").string(), "--duration", "20", "--quiet"},
      (d / "emulate1.out").string(), (d / "emulate1.err").string());
  Child emulate2({kAosat, "emulate", "--out", (d / "pass2.cadu").string(), "--duration", "20",
                  "--second-pass", "--quiet"},
                 (d / "emulate2.out").string(), (d / "emulate2.err").string());
  REQUIRE(emulate1.wait(120s) == 0);
  REQUIRE(emulate2.wait(120s) == 0);

  // Discovery tagged for this process: no other test's participants on this domain are seen.
  std::ifstream xml_in(std::string(AOSAT_SOURCE_DIR) + "/deploy/cyclonedds-loopback.xml");
  std::string xml((std::istreambuf_iterator<char>(xml_in)), std::istreambuf_iterator<char>());
  const auto at = xml.find("<Discovery>");
  REQUIRE(at != std::string::npos);
  xml.insert(at + 11, "<Tag>aosat-two-passes-" + std::to_string(::getpid()) + "</Tag>");
  std::ofstream(d / "cyclonedds.xml") << xml;
  const std::string dds = "[dds]\ndomain_id = " + std::to_string(private_domain_id()) +
                          "\ncyclone_config = \"" + (d / "cyclonedds.xml").string() + "\"\n";
  const std::uint32_t first = 3'000'000 + static_cast<std::uint32_t>(::getpid()) % 1'000'000 * 2;
  const std::uint32_t second = first + 1;

  REQUIRE(::mkfifo((d / "link1").c_str(), 0600) == 0);
  const auto ingestd_config = [&](const std::string& name, std::uint32_t pass_id,
                                  const fs::path& source) {
    std::ofstream(d / (name + ".toml"))
        << "[ingestd]\nsource = \"" << source.string() << "\"\npass_id = " << pass_id
        << "\npass_name = \"" << name << "\"\nstats_period_ms = 200\n[health]\nperiod_ms = 200\n"
        << dds;
  };
  ingestd_config("PASS-A", first, d / "link1");
  ingestd_config("PASS-B", second, d / "pass2.cadu");
  std::ofstream(d / "archiverd.toml")
      << "[archiverd]\nproduct = \"out/pass.h5\"\npass_name = \"TWO-PASSES\"\n"
      << "flush_interval_s = 0.3\nfinish_idle_s = 1.0\n[health]\nperiod_ms = 200\n"
      << dds;

  Child archiverd({kArchiverd, (d / "archiverd.toml").string()}, (d / "archiverd.out").string(),
                  (d / "archiverd.err").string());
  Child ingestd_a({kIngestd, (d / "PASS-A.toml").string()}, (d / "ingestd_a.out").string(),
                  (d / "ingestd_a.err").string());
  // The first pass's bytes, the FIFO held open: the pass is not over until it is closed.
  int fifo = -1;
  for (const auto end = Clock::now() + 60s; fifo < 0 && Clock::now() < end;) {
    // ENXIO until ingestd reads; not inherited by the children (ingestd B would hold it open)
    fifo = ::open((d / "link1").c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
    if (fifo < 0) std::this_thread::sleep_for(20ms);
  }
  INFO("ingestd A: " << ingestd_a.err());
  REQUIRE(fifo >= 0);
  ::fcntl(fifo, F_SETFL, ::fcntl(fifo, F_GETFL) & ~O_NONBLOCK);
  {
    std::ifstream in(d / "pass1.cadu", std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(fifo, bytes.data() + done, bytes.size() - done);
      REQUIRE(n > 0);
      done += static_cast<std::size_t>(n);
    }
  }
  INFO("archiverd: " << archiverd.err());
  REQUIRE(wait_for_text(archiverd, "archiving DDS pass " + std::to_string(first), 60s));

  // The next pass while the first is archived: a whole pass, complete, on the same domain.
  Child ingestd_b({kIngestd, (d / "PASS-B.toml").string()}, (d / "ingestd_b.out").string(),
                  (d / "ingestd_b.err").string());
  const bool refused = wait_for_text(archiverd,
                                     "refusing the data of DDS pass " + std::to_string(second) +
                                         ": this run archives pass " + std::to_string(first),
                                     60s);
  ::close(fifo);  // the first pass ends
  CHECK(refused);
  const auto archiver_rc = archiverd.wait(120s);
  ingestd_a.signal(SIGTERM);
  ingestd_b.signal(SIGTERM);
  CHECK(ingestd_a.wait(30s) == 0);
  CHECK(ingestd_b.wait(30s) == 0);
  INFO("archiverd: " << archiverd.err());
  REQUIRE(archiver_rc == 0);
  // Logged once, not per sample.
  const std::string log = archiverd.err();
  const std::string line = "refusing the data of DDS pass " + std::to_string(second);
  CHECK(log.find(line) == log.rfind(line));

  // The product is the first pass, whole, and nothing of the second.
  Child ingest(
      {kAosat, "ingest", (d / "pass1.cadu").string(), "--out", (d / "cli.h5").string(), "--quiet"},
      (d / "ingest.out").string(), (d / "ingest.err").string());
  REQUIRE(ingest.wait(120s) == 0);
  const auto cli = products::read_summary(d / "cli.h5");
  const auto archived = products::read_summary(d / "out/pass.h5");
  CHECK(archived.complete);
  CHECK(archived.pass_id == "TWO-PASSES");
  CHECK(archived.samples_total() > 1000);
  CHECK(samples_by_stream(archived) == samples_by_stream(cli));
  CHECK(archived.images == cli.images);
}
