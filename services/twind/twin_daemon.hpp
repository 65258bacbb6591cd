// aosat-twind: the synchronised twin as a service (issue 20, services/replay). Wiring only:
// - an experiment whose EXPERIMENT stop event arrives (live, over DDS) is queued; so is every
//   penetrometer experiment of a product the archiver announces finished (ProductStatus), so
//   a daemon started late misses nothing. The queue is SQLite through products/ (TwinQueue):
//   it survives a restart, and a replay a killed daemon left running is run again, once.
// - The replay works from the archived product (replay::replay_experiment: it reads the pass and
//   /reconstruct/spin through products/, and writes /twin/<experiment_id>/<run_name> there), so
//   a job waits until the product is announced and reconstructed (/reconstruct/spin, written by
//   `aosat reconstruct` or the reconstruct daemon), up to reconstruct_wait.
// - Jobs run on a pool of `workers` threads, never two on one product (one HDF5 writer).
// - Each replay's matched series go out as TwinObservable (observed, twin, sigma = the observed
//   noise and the ensemble scatter in quadrature), then one TwinRunStatus.
// Config: configs/twind.toml.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>

#include "aosat/dds/qos_config.hpp"

namespace aosat::twind {

struct Config {
  std::string queue = "twin_queue.sqlite";
  std::string preset = "preview";
  std::string materials;    // "" = the replay's default (configs/replay.toml)
  std::string bed_library;  // "" = $AOSAT_BED_LIBRARY, else ~/.cache/aosat/beds
  std::string run_name = "default";
  int workers = 1;
  int threads = 0;                   // OpenMP threads of each replay (0: the runtime's default)
  int ensemble = 0;                  // 0: the preset's
  double region_half_width_m = 0.0;  // > 0: overrides the preset's region around the plate
  std::chrono::milliseconds reconstruct_wait{600000};
  // Exit once a product was announced and every job with a product is done or failed (a test or
  // the main job); a ground station leaves it false.
  bool exit_when_idle = false;
  std::chrono::milliseconds health_period{1000};
  dds::NodeConfig dds;
  // `aosat-twind CONFIG --enqueue PASS.h5`: an operator queues an archived (and reconstructed)
  // product's penetrometer experiments by hand (DDS pass id 0), e.g. a pass archived while no
  // twin daemon ran; then the daemon runs as usual.
  std::string enqueue;
  static Config load(const std::filesystem::path& file);
};

int run(const Config& config, const std::atomic<bool>& stop);

}  // namespace aosat::twind
