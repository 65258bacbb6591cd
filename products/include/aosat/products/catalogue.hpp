// The SQLite catalogue of passes: one row per pass, what APIDs/streams it holds, its losses and
// its receive-chain statistics. Schema: docs/catalogue.md. The schema is created idempotently
// (CREATE ... IF NOT EXISTS) and versioned with PRAGMA user_version; every write of a pass is
// one transaction, so a reader sees a pass entirely or not at all.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "aosat/products/anomalies.hpp"
#include "aosat/products/pass_product.hpp"

namespace aosat::products {

class CatalogueError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// 1: passes, apids_seen, losses, statistics. 2: + experiments, experiment_commands. 3: +
// anomalies (with acknowledgement). An older file opened for writing gains the new tables.
inline constexpr int kCatalogueSchemaVersion = 3;

struct PassRecord {
  std::string pass_id;
  std::int64_t start_tai_ns = 0;
  std::int64_t stop_tai_ns = 0;
  std::string start_utc;  // filled by the catalogue from TAI and tai_minus_utc_s
  std::string stop_utc;
  std::string station;
  std::string product_path;
  std::string raw_path;
  std::uint64_t bytes = 0;            // CADU bytes received
  std::uint64_t frames = 0;           // good frames (RS + CRC passed, our spacecraft)
  std::uint64_t packets = 0;          // decoded packets
  std::string status = "incomplete";  // "complete" or "incomplete"
  std::int64_t tai_minus_utc_s = 37;  // ICD section 4 (configuration)
};

struct ApidRow {
  std::string pass_id;
  std::uint16_t apid = 0;
  std::string stream;
  std::uint64_t packets = 0;
  std::uint64_t samples = 0;
  std::int64_t first_tai_ns = 0;
  std::int64_t last_tai_ns = 0;
};

struct LossRow {
  std::string pass_id;
  std::string cause;
  std::uint64_t count = 0;
};

// One row of the anomalies table: the anomaly and its acknowledgement.
struct AnomalyRecord {
  std::string pass_id;
  Anomaly anomaly;
  std::string start_utc;
  bool acknowledged = false;
  std::string acknowledged_by;
  std::string acknowledged_utc;
};

enum class CatalogueAccess {
  kReadWrite,  // opens or creates, creating or upgrading the schema
  kReadOnly,   // an existing catalogue, untouched (queries: aosat experiments)
};

class Catalogue {
 public:
  // Throws CatalogueError naming the file (also for a file that is not an SQLite database).
  explicit Catalogue(const std::filesystem::path& path,
                     CatalogueAccess access = CatalogueAccess::kReadWrite);
  ~Catalogue();
  Catalogue(const Catalogue&) = delete;
  Catalogue& operator=(const Catalogue&) = delete;

  int schema_version() const;

  // Inserts or replaces the pass row only (e.g. status "incomplete" when ingest starts).
  void upsert_pass(PassRecord record);
  // One transaction: the pass row, and its apids_seen, losses, statistics, experiments and
  // experiment_commands rows replaced by those of the product summary.
  void record_pass(PassRecord record, const ProductSummary& product);

  std::optional<PassRecord> find_pass(const std::string& pass_id) const;
  std::vector<PassRecord> passes() const;  // ordered by start time
  std::vector<ApidRow> apids_seen(const std::string& pass_id) const;
  std::vector<LossRow> losses(const std::string& pass_id) const;
  std::optional<std::uint64_t> statistic(const std::string& pass_id, const std::string& name) const;
  // The experiments of a pass in table order, with their commands. Throws CatalogueError when
  // the catalogue predates the experiments table (schema version 1, opened read-only).
  std::vector<Experiment> experiments(const std::string& pass_id) const;

  // One transaction: the pass's anomalies replaced by these (the pass must be recorded, else
  // CatalogueError); an acknowledgement is kept for an anomaly raised again (same rule, stream,
  // field and start).
  void record_anomalies(const std::string& pass_id, const std::vector<Anomaly>& anomalies,
                        std::int64_t tai_minus_utc_s);
  // Every pass's anomalies ("" ) or one pass's, by pass and start. CatalogueError when the
  // catalogue predates the table (opened read-only).
  std::vector<AnomalyRecord> anomalies(const std::string& pass_id = "") const;
  // Marks anomaly `id` acknowledged by `by` at `utc`; false when no anomaly has that id.
  bool acknowledge_anomaly(const std::string& id, const std::string& by, const std::string& utc);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::products
