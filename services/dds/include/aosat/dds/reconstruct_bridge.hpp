// The reconstruction of a pass <-> the PassReconstruction topic (aosat_rc_PASS_RECONSTRUCTION,
// class status: the latest result per pass id, also for an archiver joining late). The tables and
// science cross value for value (doubles and integers exact), so the archiver writes the same
// /reconstruct as the reconstructor computed.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"
#include "aosat/products/experiment_science.hpp"
#include "aosat/products/reconstruct_product.hpp"

namespace aosat::dds {

struct PassResult {
  std::uint32_t pass_id = 0;
  bool replay = false;
  std::string product_pass;  // pass_id attribute of the product it was computed from
  products::ReconstructTables tables;
  std::vector<products::ExperimentScience> science;
};

// Row `row` of a smoothed spin table as a SpinState sample: aosat-reconstructd publishes its
// pass-end result this way, and aosat replay a stored one (replay = true).
aosat_topics_SpinState spin_state_of(const products::SpinTable& spin, std::size_t row,
                                     std::uint32_t pass_id, bool replay);

class ReconstructPublisher {
 public:
  explicit ReconstructPublisher(const Node& node);
  ~ReconstructPublisher();
  bool publish(const PassResult& result);  // false: the write timed out
  bool wait_for_acks(std::chrono::nanoseconds timeout) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class ReconstructSubscriber {
 public:
  explicit ReconstructSubscriber(const Node& node);
  ~ReconstructSubscriber();
  // Waits up to timeout for a result, then returns every one that arrived (possibly none).
  std::vector<PassResult> take(std::chrono::milliseconds timeout);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::dds
