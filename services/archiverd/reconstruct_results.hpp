// The reconstruction of the pass, as aosat-reconstructd publishes it (PassReconstruction), written
// by the archiver, the product's one writer, into the finished product: /reconstruct and
// /reconstruct/experiments through products/ (write_reconstruct, write_experiment_science).
// reconstructd computes it from the finished product, so the archiver finishes first, then
// waits for the result of its pass (matched by the product's pass_id attribute and the replay
// flag) up to [archiverd] reconstruct_wait_s.
#pragma once

#include <atomic>
#include <chrono>
#include <filesystem>
#include <optional>
#include <string>

#include "aosat/dds/reconstruct_bridge.hpp"

namespace aosat::archiverd {

class ReconstructResults {
 public:
  ReconstructResults(const dds::Node& node, std::string pass_name, bool replay);
  // Takes what arrived (a result may come before the archiver is done).
  void poll();
  // Waits up to `wait` for this pass's result and writes it into `product`; returns what happened,
  // for the health event. Throws products::ProductError when the product cannot be written.
  std::string write_into(const std::filesystem::path& product, std::chrono::milliseconds wait,
                         const std::atomic<bool>& stop);

 private:
  dds::ReconstructSubscriber sub_;
  std::string pass_name_;
  bool replay_;
  std::optional<dds::PassResult> result_;
};

}  // namespace aosat::archiverd
