// aosat-archiverd: DDS in -> HDF5 pass product + SQLite catalogue out. Every telemetry topic is
// read with its own QoS class (transient-local: an archiver started mid-pass still gets the pass
// so far), samples already archived are dropped by identity (stream, sequence count, SCLK;
// images by camera, image number, SCLK), and at the end the product and a JSON report name the
// packets and images that never arrived: per (APID, VC) the holes in the CCSDS sequence counts
// (the spacecraft numbers every packet of an APID, 133.0-B 4.1.3.4.3), per pass the holes in the
// image numbers. Config: configs/archiverd.toml.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "aosat/dds/qos_config.hpp"

namespace aosat::archiverd {

struct Config {
  std::string product = "pass.h5";
  std::string catalogue;       // "" = none
  std::string missing_report;  // "" = product + ".missing.json"
  std::string pass_name = "AOSAT-PASS";
  std::string station = "lab";
  std::string dictionary;  // "" = embedded
  // Which pass to archive: only data of this DDS pass id (none: any), and only replayed data
  // (`aosat replay`, SampleMeta.replay) when replay is true, only live data when false, so one
  // product never mixes a live pass with a replay or two passes.
  std::optional<std::uint32_t> pass_id;
  bool replay = false;
  std::chrono::milliseconds flush_interval{1000};
  // After the ingest daemon reports the pass complete, finish once nothing new arrived for this
  // long (topics are independent: the last samples may land after the statistics).
  std::chrono::milliseconds finish_idle{2000};
  bool exit_after_pass = true;
  // After finishing the product, wait this long for aosat-reconstructd's reconstruction of the
  // pass and write it as /reconstruct (reconstruct_results.hpp); 0: do not wait.
  std::chrono::milliseconds reconstruct_wait{0};
  // After finishing the product: wait this long for aosat-checkd's final anomalies and store
  // them (/anomalies, the catalogue; anomaly_store.hpp). 0: do not wait (no /anomalies).
  std::chrono::milliseconds anomalies_wait{0};
  std::chrono::milliseconds health_period{1000};
  dds::NodeConfig dds;
  static Config load(const std::filesystem::path& file);
};

int run(const Config& config, const std::atomic<bool>& stop);

}  // namespace aosat::archiverd
