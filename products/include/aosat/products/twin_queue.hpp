// The twin daemon's work queue (aosat-twind): experiments waiting for a replay, in SQLite so the
// queue survives a restart or a crash of the daemon (docs/twin_replay.md "The twin daemon"). A job
// is one (DDS pass id, experiment id): queued once however often it is announced (an experiment's
// EXPERIMENT stop seen live, then the finished product listing it). A job a dead daemon
// left running is queued again when the queue is next opened (its attempts say how often it
// started). products/ alone knows the layout.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

struct sqlite3;

namespace aosat::products {

struct TwinJob {
  std::int64_t id = 0;
  std::uint32_t dds_pass_id = 0;
  std::string pass_name;  // the product's pass id, "" until the product is announced
  std::uint32_t experiment_id = 0;
  std::string product_path;  // "" until the archiver announced the finished product
  std::string state;         // "queued", "running", "done", "failed"
  std::uint32_t attempts = 0;
  std::string result;  // done: one line (residual summary); failed: why
  std::string queued_utc, finished_utc;
};

class TwinQueue {
 public:
  // Opens (creates) the queue at path; jobs left "running" become "queued" again. Throws
  // ProductError naming the file.
  explicit TwinQueue(const std::filesystem::path& path);
  ~TwinQueue();
  TwinQueue(const TwinQueue&) = delete;
  TwinQueue& operator=(const TwinQueue&) = delete;

  // Queues the experiment unless it is already known (any state). Returns true if new.
  bool enqueue(std::uint32_t dds_pass_id, std::uint32_t experiment_id);
  // The pass's product is finished at product_path: its jobs may run.
  void set_product(std::uint32_t dds_pass_id, const std::string& pass_name,
                   const std::string& product_path);
  // The oldest queued job with a product whose product no running job uses (one writer per
  // HDF5 file), marked running (attempts + 1); none: nullopt.
  std::optional<TwinJob> claim();
  void finish(std::int64_t id, bool ok, const std::string& result);
  std::vector<TwinJob> jobs() const;  // every job, oldest first
  // The jobs of the queue at path, read only (nothing requeued): for a monitor or a test.
  static std::vector<TwinJob> read(const std::filesystem::path& path);
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  sqlite3* db_ = nullptr;
};

}  // namespace aosat::products
