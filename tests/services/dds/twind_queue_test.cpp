// aosat-twind's queue across a crash: a 60 s pass (emulated, ingested, reconstructed with the
// built `aosat`) is announced finished on ProductStatus as the archiver would; twind queues its
// penetrometer experiment and starts the replay; SIGKILL 0.5 s into it (settling the bed);
// restarted, it finds the job in its SQLite queue, replays it once more to the end, publishes the
// matched series as TwinObservable and one TwinRunStatus (attempts 2), and the product holds one
// twin run.
#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "aosat/dds/health.hpp"
#include "aosat/dds/topics.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/twin_match.hpp"
#include "aosat/products/twin_queue.hpp"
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
const std::string kTwind = kBin + "/services/twind/aosat-twind";

int run_cli(const std::vector<std::string>& argv, const fs::path& dir, const std::string& tag) {
  Child c(argv, (dir / (tag + ".out")).string(), (dir / (tag + ".err")).string());
  const auto rc = c.wait(300s);
  INFO(tag << ": " << c.err());
  return rc ? *rc : -1;
}

std::optional<products::TwinJob> only_job(const fs::path& queue) {
  if (!fs::exists(queue)) return std::nullopt;
  const auto jobs = products::TwinQueue::read(queue);
  if (jobs.size() != 1) return std::nullopt;
  return jobs[0];
}
}  // namespace

TEST_CASE("twind: SIGKILL mid-replay, restart: the queued experiment is replayed once",
          "[dds][multiprocess][twind]") {
  if (std::getenv("AOSAT_UNDER_SANITIZER")) {
    WARN("skipped under the sanitizers: a twin replay takes minutes there");
    return;
  }
  aosat::testing::TempDir tmp("twind-queue");
  const fs::path dir = tmp.path();
  const fs::path h5 = dir / "pass.h5", queue = dir / "twin_queue.sqlite";
  REQUIRE(run_cli({kAosat, "emulate", "--out", (dir / "pass.cadu").string(), "--duration", "60",
                   "--seed", "5", "--quiet"},
                  dir, "emulate") == 0);
  REQUIRE(run_cli({kAosat, "ingest", (dir / "pass.cadu").string(), "--out", h5.string(), "--quiet"},
                  dir, "ingest") == 0);
  REQUIRE(run_cli({kAosat, "reconstruct", h5.string()}, dir, "reconstruct") == 0);
  const auto experiments = products::read_summary(h5).experiments;
  REQUIRE(experiments.size() == 1);
  REQUIRE(experiments[0].kind == 2);
  const std::uint32_t exp_id = experiments[0].experiment_id;

  const std::uint32_t domain = private_domain_id();
  // A 20 mm region and one thread, as tests/services/aosat_twin_replay_test.cpp: seconds.
  std::ofstream(dir / "twind.toml")
      << "[twind]\nqueue = \"" << queue.string() << "\"\nbed_library = \""
      << (dir / "beds").string() << "\"\nregion_half_width_m = 0.02\nthreads = 1\n"
      << "exit_when_idle = true\nreconstruct_wait_s = 30\n"
      << "[health]\nperiod_ms = 200\n[dds]\ndomain_id = " << domain << "\ncyclone_config = \""
      << AOSAT_SOURCE_DIR << "/deploy/cyclonedds-loopback.xml\"\n";
  dds::Node node(loopback_config(domain));
  auto ptopic = node.topic<aosat_topics_ProductStatus>(dds::topic::kProductStatus);
  auto pwriter = node.writer(ptopic);
  auto otopic = node.topic<aosat_topics_TwinObservable>(dds::topic::kTwinObservable);
  auto oreader = node.reader(otopic);
  auto stopic = node.topic<aosat_topics_TwinRunStatus>(dds::topic::kTwinRunStatus);
  auto sreader = node.reader(stopic);

  Child first({kTwind, (dir / "twind.toml").string()}, (dir / "twind1.out").string(),
              (dir / "twind1.err").string());
  // The archiver's announcement (transient-local: a daemon joining later gets it too).
  aosat_topics_ProductStatus st{};
  st.pass_id = 11;
  dds::copy_bounded(st.pass_name, std::string("TWIN-PASS"));
  dds::copy_bounded(st.product_path, fs::absolute(h5).string());
  st.complete = true;
  st.t_utc_ns = 1;
  pwriter.write(st);
  // Running: kill it mid-replay.
  std::optional<products::TwinJob> job;
  for (auto end = Clock::now() + 60s; Clock::now() < end;) {
    job = only_job(queue);
    if (job && job->state == "running") break;
    std::this_thread::sleep_for(50ms);
  }
  INFO("first twind: " << first.err());
  REQUIRE(job);
  REQUIRE(job->state == "running");
  CHECK(job->experiment_id == exp_id);
  CHECK(job->dds_pass_id == 11);
  CHECK(job->pass_name == "TWIN-PASS");
  CHECK(job->attempts == 1);
  // Half a second in: the first replay of an empty bed library is still settling its bed.
  std::this_thread::sleep_for(500ms);
  first.signal(SIGKILL);
  CHECK(first.wait(10s) == 128 + SIGKILL);
  CHECK_FALSE(products::has_group(h5, "/twin"));  // killed before it wrote anything
  job = only_job(queue);
  REQUIRE(job);
  CHECK(job->state == "running");  // as the dead daemon left it

  Child second({kTwind, (dir / "twind.toml").string()}, (dir / "twind2.out").string(),
               (dir / "twind2.err").string());
  std::vector<aosat_topics_TwinRunStatus> statuses;
  std::uint64_t observables = 0;
  const auto take = [&]() {
    oreader.take_each(
        [&](const aosat_topics_TwinObservable& o, const dds_sample_info_t&) {
          ++observables;
          CHECK(o.pass_id == 11);
        },
        std::size_t{1} << 24);
    sreader.take_each([&](const aosat_topics_TwinRunStatus& s, const dds_sample_info_t&) {
      statuses.push_back(s);
    });
  };
  std::optional<int> rc;
  for (auto end = Clock::now() + 400s; Clock::now() < end && !rc;) {
    take();
    rc = second.wait(100ms);
  }
  INFO("second twind: " << second.err());
  REQUIRE(rc);
  CHECK(*rc == 0);
  std::this_thread::sleep_for(200ms);
  take();
  CHECK(second.err().find("1 jobs a previous run left unfinished") != std::string::npos);
  job = only_job(queue);
  REQUIRE(job);
  CHECK(job->state == "done");
  CHECK(job->attempts == 2);
  REQUIRE(statuses.size() == 1);
  CHECK(statuses[0].ok);
  CHECK(statuses[0].attempts == 2);
  CHECK(statuses[0].experiment_id == exp_id);
  // One run in the product, and every matched entry of it published.
  const auto runs = products::list_twin_runs(h5);
  REQUIRE(runs.size() == 1);
  CHECK(runs[0].experiment_id == exp_id);
  const auto run = products::read_twin_run(h5, exp_id, "default");
  std::uint64_t entries = 0;
  for (const auto& s : run.series) entries += std::min(s.observed.size(), s.twin.size());
  CHECK(entries > 1000);
  CHECK(statuses[0].observables == entries);
  CHECK(observables == entries);
}
