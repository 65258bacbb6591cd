#include "twin_daemon.hpp"

#include <malloc.h>

#include <cmath>
#include <cstdlib>
#include <deque>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "aosat/common/toml_config.hpp"
#include "aosat/dds/health.hpp"
#include "aosat/dds/topics.hpp"
#include "aosat/products/pass_product.hpp"
#include "aosat/products/pass_tables.hpp"
#include "aosat/products/twin_queue.hpp"
#include "aosat/replay/replay.hpp"

namespace aosat::twind {

namespace {
const char* kName = "twind";
constexpr std::uint8_t kPenetrometer = 2;  // ICD EVENT EXPERIMENT kind; the replay's only scene

std::int64_t utc_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::filesystem::path default_bed_library() {
  if (const char* e = std::getenv("AOSAT_BED_LIBRARY"); e && *e) return e;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
    return std::filesystem::path(x) / "aosat" / "beds";
  if (const char* h = std::getenv("HOME"); h && *h)
    return std::filesystem::path(h) / ".cache" / "aosat" / "beds";
  return "aosat-beds";
}
}  // namespace

Config Config::load(const std::filesystem::path& file) {
  const toml::table root = config::parse_file(file.string());
  const config::Table t(root, file.string());
  t.allow_only({"twind", "health", "dds"});
  const auto base = std::filesystem::absolute(file).parent_path();
  const auto resolve = [&](const std::string& s) -> std::string {
    if (s.empty() || std::filesystem::path(s).is_absolute()) return s;
    return (base / s).lexically_normal().string();
  };
  Config c;
  const config::Table a = t.sub("twind");
  a.allow_only({"queue", "preset", "materials", "bed_library", "run_name", "workers", "threads",
                "ensemble", "region_half_width_m", "reconstruct_wait_s", "exit_when_idle"});
  c.queue = resolve(a.string_or("queue", c.queue));
  c.preset = a.string_or("preset", c.preset);
  try {
    replay::preset_named(c.preset);
  } catch (const std::exception& e) {
    a.fail("preset", e.what());
  }
  c.materials = resolve(a.string_or("materials", ""));
  c.bed_library = resolve(a.string_or("bed_library", ""));
  c.run_name = a.string_or("run_name", c.run_name);
  c.workers = static_cast<int>(a.number_in_or("workers", 1, 64, 1));
  c.threads = static_cast<int>(a.number_in_or("threads", 0, 1024, 0));
  c.ensemble = static_cast<int>(a.number_in_or("ensemble", 0, 64, 0));
  c.region_half_width_m = a.number_in_or("region_half_width_m", 0.0, 1.0, 0.0);
  c.reconstruct_wait = std::chrono::milliseconds(
      static_cast<long>(a.number_in_or("reconstruct_wait_s", 0.0, 86400.0, 600.0) * 1000.0));
  c.exit_when_idle = a.boolean_or("exit_when_idle", false);
  if (auto h = t.sub_if("health")) {
    h->allow_only({"period_ms"});
    c.health_period = std::chrono::milliseconds(
        static_cast<long>(h->number_in_or("period_ms", 10.0, 60000.0, 1000.0)));
  }
  if (auto dd = t.sub_if("dds")) c.dds = dds::NodeConfig::from_table(*dd, base);
  return c;
}

int run(const Config& cfg, const std::atomic<bool>& stop) {
  products::TwinQueue queue(cfg.queue);  // requeues what a dead daemon left running
  std::mutex queue_mutex;                // one SQLite connection, several workers
  std::size_t requeued = 0;
  for (const auto& j : queue.jobs()) requeued += j.state == "queued" && j.attempts > 0 ? 1 : 0;
  if (!cfg.enqueue.empty()) {
    const auto summary = products::read_summary(cfg.enqueue);
    for (const auto& x : summary.experiments)
      if (x.kind == kPenetrometer && !x.stop_lost) queue.enqueue(0, x.experiment_id);
    queue.set_product(0, summary.pass_id, std::filesystem::absolute(cfg.enqueue).string());
  }

  dds::Node node(cfg.dds);
  dds::HealthPublisher health(node, kName, cfg.health_period);
  std::mutex health_mutex;
  auto exp_topic = node.topic<aosat_topics_EventExperiment>(dds::topic::kEventExperiment);
  auto exp_reader = node.reader(exp_topic);
  auto product_topic = node.topic<aosat_topics_ProductStatus>(dds::topic::kProductStatus);
  auto product_reader = node.reader(product_topic);
  auto obs_topic = node.topic<aosat_topics_TwinObservable>(dds::topic::kTwinObservable);
  auto obs_writer = node.writer(obs_topic);
  auto status_topic = node.topic<aosat_topics_TwinRunStatus>(dds::topic::kTwinRunStatus);
  auto status_writer = node.writer(status_topic);
  const auto event = [&](const std::string& text) {
    std::lock_guard lock(health_mutex);
    health.event(text);
  };
  event("up: queue " + cfg.queue + " (" + std::to_string(requeued) +
        " jobs a previous run left unfinished, queued again), preset " + cfg.preset + ", " +
        std::to_string(cfg.workers) + " worker(s)");
  std::atomic<std::uint64_t> done{0}, failed{0}, published{0};
  // TwinObservable is keyed by the observable's name, so every replay writes the same instances.
  // Its QoS class (twin, configs/qos.toml) is transient-local so that a console or archiver that
  // joins late gets the newest replay's series; before a replay publishes, the names the previous
  // one wrote are unregistered, which drops their history from the writer's cache (Cyclone
  // deletes an unregistered instance's transient-local index entry). The writer then keeps one
  // replay, not every replay since the daemon started: in the soak that history grew twind by
  // about 10 MB a pass until the per-instance durability depth was reached
  // (bench/results/soak_bench.txt). One replay publishes at a time (workers may replay together).
  std::mutex publish_mutex;
  std::set<std::string> previous_names;
  std::atomic<int> running{0};
  // A restart with work left over counts as having seen its product (exit_when_idle).
  bool product_seen = false;
  for (const auto& j : queue.jobs()) product_seen = product_seen || !j.product_path.empty();

  // One job: wait for the reconstruction, replay, publish.
  const auto work = [&](products::TwinJob job) {
    const auto t0 = std::chrono::steady_clock::now();
    aosat_topics_TwinRunStatus st{};
    st.pass_id = job.dds_pass_id;
    st.experiment_id = job.experiment_id;
    dds::copy_bounded(st.pass_name, job.pass_name);
    dds::copy_bounded(st.run_name, cfg.run_name);
    dds::copy_bounded(st.preset, cfg.preset);
    st.attempts = job.attempts;
    std::string message;
    bool ok = false;
    try {
      // Reads of a product another process is writing may fail: that is "not yet" too.
      const auto reconstructed = [&]() {
        try {
          return products::has_group(job.product_path, "/reconstruct/spin");
        } catch (const std::exception&) {
          return false;
        }
      };
      while (!reconstructed()) {
        if (stop.load()) throw std::runtime_error("stopped before the product was reconstructed");
        if (std::chrono::steady_clock::now() - t0 > cfg.reconstruct_wait)
          throw std::runtime_error(job.product_path +
                                   " has no /reconstruct/spin (not reconstructed within "
                                   "reconstruct_wait_s)");
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
      }
      replay::ReplayOptions o;
      o.pass_h5 = job.product_path;
      o.experiment_id = job.experiment_id;
      o.preset = cfg.preset;
      o.materials_file = cfg.materials;
      o.bed_library =
          cfg.bed_library.empty() ? default_bed_library() : std::filesystem::path(cfg.bed_library);
      o.run_name = cfg.run_name;
      o.threads = cfg.threads;
      o.ensemble = cfg.ensemble;
      o.region_half_width_m = cfg.region_half_width_m;
      o.quiet = true;
      o.software_version = std::string("aosat-twind ") + AOSAT_VERSION;
      event("replaying experiment " + std::to_string(job.experiment_id) + " of " +
            job.product_path + " (attempt " + std::to_string(job.attempts) + ")");
      std::ostringstream progress;
      const replay::ReplayReport r = replay::replay_experiment(o, progress);
      std::uint64_t n = 0;
      std::lock_guard publishing(publish_mutex);
      for (const auto& old_name : previous_names) {
        aosat_topics_TwinObservable key{};
        dds::copy_bounded(key.name, old_name);
        obs_writer.unregister_instance(key);
      }
      previous_names.clear();
      for (const auto& s : r.run.series) {
        for (std::size_t i = 0; i < s.t_tai_ns.size(); ++i)
          for (std::size_t ch = 0; ch < s.channels; ++ch) {
            const std::size_t j = i * s.channels + ch;
            if (j >= s.observed.size() || j >= s.twin.size()) continue;
            aosat_topics_TwinObservable ob{};
            const std::string name =
                s.channels > 1
                    ? s.name + "[" +
                          (ch < s.channel_names.size() ? s.channel_names[ch] : std::to_string(ch)) +
                          "]"
                    : s.name;
            dds::copy_bounded(ob.name, name);
            previous_names.insert(name);
            ob.pass_id = job.dds_pass_id;
            ob.t_tai_ns = s.t_tai_ns[i];
            ob.observed = s.observed[j];
            ob.twin = s.twin[j];
            const double so = j < s.observed_sigma.size() ? s.observed_sigma[j] : 0.0;
            const double sc = j < s.twin_scatter.size() ? s.twin_scatter[j] : 0.0;
            ob.sigma = std::sqrt(so * so + sc * sc);
            dds::copy_bounded(ob.unit, s.unit);
            obs_writer.write(ob);
            ++n;
          }
      }
      st.observables = n;
      published += n;
      if (!r.residuals.empty()) {
        st.chi2_per_dof = r.residuals.front().chi2_per_dof;
        st.rms_residual = r.residuals.front().rms_residual;
      }
      std::ostringstream m;
      for (const auto& s : r.residuals)
        m << (m.tellp() > 0 ? "; " : "") << s.name << " rms " << s.rms_residual << " " << s.unit
          << " chi2/dof " << s.chi2_per_dof << " (" << s.points << " points)";
      message = m.str();
      ok = true;
    } catch (const std::exception& e) {
      message = e.what();
    }
    st.ok = ok;
    st.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    dds::copy_bounded(st.message, message);
    st.t_utc_ns = utc_now_ns();
    obs_writer.wait_for_acks(std::chrono::seconds(10));
    status_writer.write(st);
    {
      std::lock_guard lock(queue_mutex);
      queue.finish(job.id, ok, message);
    }
    (ok ? done : failed) += 1;
    // The replay's transient allocations (the DEM engine, the product's tables) are freed by now,
    // but glibc keeps freed pages inside its arenas mapped: measured with malloc_stats() in the
    // soak, twind's heap in use stayed at 18.0-18.5 MB from one replay to the next while the
    // arenas' system bytes grew 21.3 -> 25.9 MB (pass 1 -> 2). malloc_trim(0) hands the free
    // pages of every arena back to the kernel (glibc >= 2.8 also releases those below the top),
    // so the RSS between two passes is what the daemon holds, not the replay's high-water mark.
    malloc_trim(0);
    event(std::string(ok ? "replayed" : "FAILED") + " experiment " +
          std::to_string(job.experiment_id) + " of " + job.product_path + " (attempt " +
          std::to_string(job.attempts) + "): " + message);
  };

  struct Worker {
    std::thread thread;
    std::shared_ptr<std::atomic<bool>> finished;
  };
  std::deque<Worker> pool;
  health.set_state(aosat_topics_RUNNING);
  health.tick(true);
  while (!stop.load()) {
    // Experiments ended live: queued now, replayed once their product is there.
    exp_reader.take_each([&](const aosat_topics_EventExperiment& e, const dds_sample_info_t&) {
      if (e.start || e.kind != kPenetrometer || e.meta.replay) return;
      std::lock_guard lock(queue_mutex);
      if (queue.enqueue(e.meta.pass_id, e.experiment_id))
        event("experiment " + std::to_string(e.experiment_id) + " of pass " +
              std::to_string(e.meta.pass_id) + " ended: queued");
    });
    // Finished products: every penetrometer experiment they hold, then the product path.
    product_reader.take_each([&](const aosat_topics_ProductStatus& p, const dds_sample_info_t&) {
      // Announcements are idempotent (a job is queued once), so one repeated to a restarted
      // daemon by the writer's history changes nothing. While the archiver still writes into the
      // product (its anomalies) the replay, which writes /twin, waits for its next announcement.
      if (p.pending_writes) return;
      product_seen = true;
      std::vector<products::Experiment> exps;
      try {
        exps = products::read_summary(p.product_path).experiments;
      } catch (const std::exception& e) {
        event(std::string("announced product unreadable: ") + e.what());
        return;
      }
      std::lock_guard lock(queue_mutex);
      for (const auto& x : exps)
        if (x.kind == kPenetrometer && !x.stop_lost) queue.enqueue(p.pass_id, x.experiment_id);
      queue.set_product(p.pass_id, p.pass_name, p.product_path);
      event(std::string("product ") + p.product_path + " of pass " + std::to_string(p.pass_id) +
            " finished: its experiments may run");
    });
    // Start what can run.
    while (running.load() < cfg.workers) {
      std::optional<products::TwinJob> job;
      {
        std::lock_guard lock(queue_mutex);
        job = queue.claim();
      }
      if (!job) break;
      ++running;
      auto finished = std::make_shared<std::atomic<bool>>(false);
      pool.push_back({std::thread([&, j = *job, finished]() {
                        work(j);
                        --running;
                        finished->store(true);
                      }),
                      finished});
    }
    // Join finished workers now, not at exit: an unjoined thread keeps its stack mapped, so a
    // daemon that replays a pass an orbit for weeks would keep one stack per replay.
    for (auto it = pool.begin(); it != pool.end();) {
      if (it->finished->load()) {
        it->thread.join();
        it = pool.erase(it);
      } else {
        ++it;
      }
    }
    std::size_t pending = 0, waiting_product = 0;
    {
      std::lock_guard lock(queue_mutex);
      for (const auto& j : queue.jobs()) {
        if (j.state == "queued" || j.state == "running") ++pending;
        if (j.state == "queued" && j.product_path.empty()) ++waiting_product;
      }
    }
    {
      std::lock_guard lock(health_mutex);
      health.set_counter("replays_done", done);
      health.set_counter("replays_failed", failed);
      health.set_counter("replays_running", static_cast<std::uint64_t>(running.load()));
      health.set_counter("jobs_pending", pending);
      health.set_counter("jobs_waiting_for_product", waiting_product);
      health.set_counter("observables_published", published);
      health.tick();
    }
    if (cfg.exit_when_idle && product_seen && running.load() == 0 && pending == waiting_product)
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  if (stop.load())
    event("SIGTERM: no new replay starts; waiting for the " + std::to_string(running.load()) +
          " running (a replay cannot be interrupted; a SIGKILL leaves it queued for the next run)");
  for (auto& w : pool) w.thread.join();
  {
    std::lock_guard lock(health_mutex);
    health.set_state(aosat_topics_STOPPING);
    health.set_counter("replays_done", done);
    health.set_counter("replays_failed", failed);
    health.event("stopping: " + std::to_string(done.load()) + " replays done, " +
                 std::to_string(failed.load()) + " failed");
    health.tick(true);
  }
  status_writer.wait_for_acks(std::chrono::seconds(5));
  return failed.load() > 0 ? 1 : 0;
}

}  // namespace aosat::twind
