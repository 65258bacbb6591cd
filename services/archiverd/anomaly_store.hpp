// The archiver's hook for the later stages (issue 20): it announces each finished product on
// the ProductStatus topic (aosat-checkd, and any stage that works from the archive, reads it
// from there), and stores the final anomalies aosat-checkd publishes for it (Anomaly topic,
// provisional = false, closed by one AnomalyRun) through products/: /anomalies in the product and
// the pass's rows of the catalogue's anomalies table, as `aosat check --catalogue` would.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"
#include "aosat/products/anomalies.hpp"
#include "aosat/products/catalogue.hpp"

namespace aosat::archiverd {

class AnomalyStore {
 public:
  explicit AnomalyStore(const dds::Node& node);
  ~AnomalyStore();

  // The product of pass_name is finished and readable at product_path; pending_writes: this
  // daemon will still write into it (the anomalies), and announces it again when done.
  void announce(std::uint32_t pass_id, const std::string& pass_name,
                const std::filesystem::path& product_path, const std::string& catalogue_path,
                bool complete, bool pending_writes);
  // Waits (up to timeout) until the readers have the last announcement.
  void wait_for_acks(std::chrono::milliseconds timeout);
  // Takes what arrived; true once the final check of pass_name is complete (its AnomalyRun and
  // every final anomaly it counts).
  bool poll(const std::string& pass_name);
  // Writes them (the run must be complete). Returns how many.
  std::size_t store(const std::string& pass_name, const std::filesystem::path& product,
                    products::Catalogue* catalogue, std::int64_t tai_minus_utc_s);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::archiverd
