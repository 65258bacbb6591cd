// aosat-ingestd: station TCP (or file) in -> raw CADU archive -> receive chain -> DDS out, with
// decode statistics and a health heartbeat. Resumes a pass after a crash: the raw archive of the
// pass is decoded and published again first (the archiver drops what it already holds by sample
// identity), then the live stream continues. Config: configs/ingestd.toml.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>

#include "aosat/dds/qos_config.hpp"

namespace aosat::ingestd {

struct Config {
  std::string source = "tcp://127.0.0.1:5000";  // tcp://HOST:PORT or a file/FIFO
  double connect_timeout_s = 30.0;
  std::uint32_t pass_id = 1;  // DDS pass id (SampleMeta.pass_id)
  // pass_id = "auto": each pass gets a new id, the UTC second (Unix time) it starts at, unless
  // the previous run stopped before its pass ended: then that pass is resumed under its id. The
  // last pass id and whether it ended are kept in pass_state (beside the raw archive).
  bool auto_pass_id = false;
  // Archive/product name of the pass; "{pass_id}" in it and in raw_archive is the pass id
  // (aosat/dds/pass_names.hpp), so each pass has its own raw archive without editing the config.
  std::string pass_name = "AOSAT-PASS";
  std::string station = "lab";
  std::string raw_archive;      // "" = none (then no resume after a crash)
  double bit_rate_bps = 1.0e6;  // ERT = first byte + offset / rate (ingest LinkClock)
  std::string dictionary;       // "" = embedded configs/telemetry_dictionary.toml
  std::chrono::milliseconds stats_period{1000};
  std::chrono::milliseconds health_period{1000};
  bool exit_after_pass = false;  // false: stay up after the pass, serving late joiners
  dds::NodeConfig dds;

  // Reads and checks the file (unknown keys and bad values named with file:line:key).
  static Config load(const std::filesystem::path& file);
  // Where an automatic pass id's state is kept: "ingestd.pass" in raw_archive's folder ("" when
  // there is no raw archive: then every run is a new pass).
  std::filesystem::path pass_state() const;
};

// Runs until the pass ends (exit_after_pass) or stop becomes true; returns the exit code.
int run(const Config& config, const std::atomic<bool>& stop);

}  // namespace aosat::ingestd
