// `aosat ingest` killed with SIGKILL mid-pass: the product it leaves opens (aosat info says it
// is incomplete) and holds everything the ingest had reported as written on stderr; the raw
// archive holds the bytes received, and ingesting it again completes the pass.
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <thread>

#include "aosat/products/pass_product.hpp"
#include "run_process.hpp"

using namespace aosat::testing;
using nlohmann::json;

namespace {

const std::string kAosat = AOSAT_EXE;

struct Reported {
  unsigned long long samples = 0, images = 0, bytes = 0;
  int lines = 0;
};

// The last "aosat ingest: written samples=N images=N rejections=N bytes=N" line.
Reported last_reported(const std::filesystem::path& log) {
  Reported r;
  const std::regex line(
      R"(aosat ingest: written samples=(\d+) images=(\d+) rejections=\d+ bytes=(\d+))");
  std::istringstream in(slurp(log));
  std::string l;
  while (std::getline(in, l)) {
    std::smatch m;
    if (!std::regex_search(l, m, line)) continue;
    r.samples = std::stoull(m[1]);
    r.images = std::stoull(m[2]);
    r.bytes = std::stoull(m[3]);
    ++r.lines;
  }
  return r;
}

// Feeds `bytes` into the FIFO at about `bytes_per_s` (paced chunk by chunk, never catching up
// in a burst), stopping early when `stop` is set or the reader dies (EPIPE). With keep_open the
// FIFO stays open afterwards (no end of stream) until stop. Never blocks forever: the FIFO is
// opened non-blocking, retried until a reader is there or `stop`.
void feed(const std::string& fifo, const std::string& bytes, double bytes_per_s, bool keep_open,
          std::atomic<bool>& stop) {
  int fd = -1;
  while (!stop && (fd = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK)) < 0)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  if (fd < 0) return;
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  const std::size_t chunk = 8192;
  const auto pause = std::chrono::duration<double>(double(chunk) / bytes_per_s);
  for (std::size_t off = 0; off < bytes.size() && !stop;) {
    const ssize_t n = ::write(fd, bytes.data() + off, std::min(chunk, bytes.size() - off));
    if (n <= 0) break;
    off += static_cast<std::size_t>(n);
    std::this_thread::sleep_for(pause);
  }
  while (keep_open && !stop) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ::close(fd);
}

struct KilledRun {
  Reported reported;
  aosat::products::ProductSummary summary;
  std::string raw;
};

// Starts ingest on a FIFO fed with `stream`, kills it with SIGKILL when `ready` says so.
template <typename Ready>
KilledRun run_and_kill(const std::filesystem::path& dir, const std::string& stream,
                       double bytes_per_s, bool keep_open, Ready ready) {
  const std::string fifo = (dir / "link.fifo").string();
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  const auto h5 = dir / "killed.h5";
  const auto raw = dir / "killed.cadu";
  const auto log = dir / "ingest.err";
  const pid_t pid = spawn({kAosat, "ingest", fifo, "--out", h5.string(), "--raw", raw.string(),
                           "--flush-interval", "0.1", "--ert-start", "2026-12-13T12:00:00Z"},
                          dir / "ingest.out", log);
  REQUIRE(pid > 0);
  std::atomic<bool> stop{false};
  std::thread feeder(feed, fifo, std::cref(stream), bytes_per_s, keep_open, std::ref(stop));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (!ready(log, raw) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ::kill(pid, SIGKILL);
  const int code = wait_exit(pid);
  stop = true;
  feeder.join();
  CHECK(code == -1);  // killed, not exited
  KilledRun k;
  k.reported = last_reported(log);
  k.summary = aosat::products::read_summary(h5);
  k.raw = slurp(raw);
  return k;
}

std::map<std::string, std::uint64_t> samples_by_stream(const aosat::products::ProductSummary& s) {
  std::map<std::string, std::uint64_t> m;
  for (const auto& st : s.streams) m[st.name] = st.samples;
  return m;
}

}  // namespace

TEST_CASE("ingest killed while decoding leaves a product holding what it reported as written",
          "[cli][sigkill]") {
  ::signal(SIGPIPE, SIG_IGN);  // the feeder writes into a FIFO whose reader gets killed
  const auto dir = scratch_dir("sigkill-mid");
  const auto cadu = dir / "pass.cadu";
  REQUIRE(run({kAosat, "emulate", "--out", cadu.string(), "--duration", "40", "--quiet"}, dir)
              .exit_code == 0);
  const std::string stream = slurp(cadu);
  // About 2 MB/s: the 5 MB pass takes ~2.5 s; kill after the second flush, while bytes flow.
  const auto k = run_and_kill(dir, stream, 2.0e6, false, [](const auto& log, const auto&) {
    return last_reported(log).lines >= 2;
  });
  REQUIRE(k.reported.lines >= 2);
  REQUIRE(k.reported.samples > 0);
  CHECK(k.reported.bytes < stream.size());  // really mid-pass
  // The product opens, says it is incomplete, and holds at least what was reported.
  CHECK_FALSE(k.summary.complete);
  CHECK(k.summary.samples_total() >= k.reported.samples);
  CHECK(k.summary.images >= k.reported.images);
  const auto info = run({kAosat, "info", (dir / "killed.h5").string(), "--json"}, dir);
  REQUIRE(info.exit_code == 0);
  const auto j = json::parse(info.out);
  CHECK(j["complete"] == false);
  CHECK(j["samples_total"].get<unsigned long long>() >= k.reported.samples);
  // The raw archive is a prefix of the stream, at least as long as what was decoded.
  CHECK(k.raw.size() >= k.reported.bytes);
  CHECK(stream.compare(0, k.raw.size(), k.raw) == 0);
  // Ingesting the raw archive again completes the pass: a complete product with every sample of
  // the killed one (and those still in its buffers).
  const auto again = dir / "again.h5";
  REQUIRE(
      run({kAosat, "ingest", (dir / "killed.cadu").string(), "--out", again.string(), "--quiet"},
          dir)
          .exit_code == 0);
  const auto s = aosat::products::read_summary(again);
  CHECK(s.complete);
  CHECK(s.samples_total() >= k.summary.samples_total());
  CHECK(s.images >= k.summary.images);
  const auto before = samples_by_stream(k.summary);
  const auto after = samples_by_stream(s);
  for (const auto& [name, n] : before) {
    INFO("stream " << name);
    CHECK(after.at(name) >= n);
  }
}

TEST_CASE("ingest killed before the end of stream: the raw archive completes the whole pass",
          "[cli][sigkill]") {
  ::signal(SIGPIPE, SIG_IGN);
  const auto dir = scratch_dir("sigkill-end");
  const auto cadu = dir / "pass.cadu";
  REQUIRE(run({kAosat, "emulate", "--out", cadu.string(), "--duration", "20", "--quiet"}, dir)
              .exit_code == 0);
  const std::string stream = slurp(cadu);
  // Every byte delivered, the link still open (no end of stream yet): kill once all is archived.
  const auto size = stream.size();
  const auto k = run_and_kill(dir, stream, 2.0e7, true, [size](const auto&, const auto& raw) {
    std::error_code ec;
    const auto n = std::filesystem::file_size(raw, ec);
    return !ec && n >= size;
  });
  CHECK_FALSE(k.summary.complete);
  CHECK(k.summary.samples_total() >= k.reported.samples);
  REQUIRE(k.raw == stream);
  // Decoding the archive gives exactly what decoding the whole stream gives: all samples present.
  const auto from_raw = dir / "from_raw.h5";
  const auto direct = dir / "direct.h5";
  REQUIRE(
      run({kAosat, "ingest", (dir / "killed.cadu").string(), "--out", from_raw.string(), "--quiet"},
          dir)
          .exit_code == 0);
  REQUIRE(
      run({kAosat, "ingest", cadu.string(), "--out", direct.string(), "--quiet"}, dir).exit_code ==
      0);
  const auto a = aosat::products::read_summary(from_raw);
  const auto b = aosat::products::read_summary(direct);
  CHECK(a.complete);
  CHECK(a.samples_total() == b.samples_total());
  CHECK(samples_by_stream(a) == samples_by_stream(b));
  CHECK(a.images == b.images);
  CHECK(a.samples_total() >= k.summary.samples_total());
}
