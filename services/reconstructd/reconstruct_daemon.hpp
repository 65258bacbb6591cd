// aosat-reconstructd: DDS in -> reconstruction -> DDS out (docs/dds.md). While a pass arrives it
// runs the spin filter over the latest samples and publishes SpinState every live_period_s, and
// publishes the BedProfile of every laser image as it arrives. At the pass end (the ingest
// daemon's DecodeStats say pass_complete, then finish_idle_s without data) it waits for the
// archiver's finished product, runs the pass's reconstruction on it (reconstruction::
// reconstruct_pass, the code of `aosat reconstruct`), publishes the smoothed (RTS) SpinState of
// every step, a GrainTrack per track and the whole result (PassReconstruction), which the
// archiver, the product's only writer, writes as /reconstruct. The final result reads the
// product, not the samples it saw, so a reconstructd killed and restarted mid-pass still gives
// the same /reconstruct. Config: configs/reconstructd.toml.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "aosat/dds/qos_config.hpp"

namespace aosat::reconstructd {

struct Config {
  std::string product = "pass.h5";       // the archiver's product of the pass (read at pass end)
  std::string geometry;                  // "" = the nominal laboratory (ICD 5)
  std::string dictionary;                // "" = embedded
  std::optional<std::uint32_t> pass_id;  // only this DDS pass id (none: any)
  bool replay = false;                   // only replayed data when true, only live when false
  std::chrono::milliseconds live_period{1000};
  double live_window_s = 20.0;
  std::chrono::milliseconds finish_idle{2000};
  std::chrono::milliseconds product_wait{120000};
  bool exit_after_pass = true;
  std::chrono::milliseconds health_period{1000};
  dds::NodeConfig dds;
  static Config load(const std::filesystem::path& file);
};

int run(const Config& config, const std::atomic<bool>& stop);

}  // namespace aosat::reconstructd
