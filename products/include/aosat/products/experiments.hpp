// The experiments of a pass: which experiment ran when, and the device commands it issued,
// derived from the EVENT packets (ICD APID 0x050: type 6 EXPERIMENT start/stop, types 1-5, 7, 8
// device commands) and bounded, where a start or stop event was lost, by the housekeeping
// (APID 0x010: experiment_id in mode 2 "experiment"). Plain data and a plain function here; the
// HDF5 and SQLite forms are written by PassProduct::finish() and Catalogue::record_pass()
// (docs/products.md, docs/catalogue.md).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace aosat::products {

// EVENT type byte of EXPERIMENT (ICD 0x050); every other event type is a device command.
inline constexpr std::uint8_t kExperimentEventType = 6;
// HK mode of a running experiment (ICD 0x010: 0 safe, 1 idle, 2 experiment, 3 downlink).
inline constexpr std::uint8_t kHkModeExperiment = 2;

// ICD 0x050 EXPERIMENT kind: 1 settle, 2 penetrometer, 3 vibration, 4 gas jet, 5 bead impact,
// 6 coupon. "unknown" for 0 (no EXPERIMENT event of that experiment arrived) or any other value.
const char* experiment_kind_name(std::uint8_t kind);

// What an experiment's start or stop time rests on.
enum class ExperimentBound : std::uint8_t {
  kEvent,      // its own EXPERIMENT start/stop event
  kHk,         // first/last HK sample in experiment mode carrying its experiment_id (the
               // experiment ran at least from/until then; the true end may lie further out)
  kNeighbour,  // the nearest EXPERIMENT event of another experiment (one experiment runs at a
               // time: HK carries a single experiment_id), the true end lies inside
  kPass,       // the first/last sample of the pass: nothing narrower is known
};
const char* experiment_bound_name(ExperimentBound bound);  // "event", "hk", "neighbour", "pass"
// Inverse of the above; throws std::invalid_argument naming the text.
ExperimentBound experiment_bound_from_name(const std::string& name);

// ---- Inputs: rows of the product's streams, in any order, duplicates allowed ------------------

// One EVENT_EXPERIMENT row.
struct ExperimentMarker {
  std::int64_t t_tai_ns = 0;
  std::uint64_t sclk_ticks = 0;
  bool start = false;
  std::uint16_t experiment_id = 0;
  std::uint8_t kind = 0;
};

// One row of a device command stream (EVENT_VIBRATOR, EVENT_GASJET, ...).
struct DeviceEvent {
  std::string name;  // the case name of the dictionary: "VIBRATOR"
  std::uint8_t type = 0;
  std::int64_t t_tai_ns = 0;
  std::uint64_t sclk_ticks = 0;
  std::uint64_t row = 0;    // its row in /events/EVENT_<name> (product order)
  std::string fields_json;  // its fields as a JSON object, raw values: {"id":3,"on":1,...}
};

// One HK row (only mode and experiment_id matter here).
struct HkMark {
  std::int64_t t_tai_ns = 0;
  std::uint64_t sclk_ticks = 0;
  std::uint8_t mode = 0;
  std::uint16_t experiment_id = 0;
};

struct ExperimentInputs {
  std::vector<ExperimentMarker> markers;
  std::vector<DeviceEvent> commands;
  std::vector<HkMark> hk;
  // Coverage of the pass (first and last sample or image TAI): the widest bound of a lost end.
  std::int64_t pass_start_tai_ns = 0;
  std::int64_t pass_stop_tai_ns = 0;
};

// ---- Output -----------------------------------------------------------------------------------

struct ExperimentCommand {
  std::string name;  // "VIBRATOR"
  std::uint8_t type = 0;
  std::int64_t t_tai_ns = 0;
  std::uint64_t sclk_ticks = 0;
  std::uint64_t event_row = 0;  // row in /events/EVENT_<name> of the product
  std::string fields_json;
  bool operator==(const ExperimentCommand&) const = default;
};

struct Experiment {
  std::uint16_t experiment_id = 0;
  std::uint8_t kind = 0;  // from the start event (the stop's when the start was lost); 0 unknown
  std::int64_t start_tai_ns = 0;
  std::int64_t stop_tai_ns = 0;
  std::uint64_t start_sclk_ticks = 0;  // SCLK of what the bound rests on; 0 for kPass
  std::uint64_t stop_sclk_ticks = 0;
  bool start_lost = false;  // no EXPERIMENT start event of it arrived
  bool stop_lost = false;
  ExperimentBound start_bound = ExperimentBound::kEvent;
  ExperimentBound stop_bound = ExperimentBound::kEvent;
  std::vector<ExperimentCommand> commands;  // sorted by TAI
  bool operator==(const Experiment&) const = default;
};

// The experiments of a pass, sorted by start TAI (then stop TAI, then experiment_id).
//
// - Markers and commands are sorted by TAI (SCLK breaks ties; playback arrives out of order)
//   and exact duplicates (same SCLK and content, a re-dump or the real-time and recorded copy of
//   one event) are kept once.
// - Per experiment_id, a start opens an experiment and the next stop closes it; an id used again
//   later is another experiment. A start while one of the same id is open means the first stop
//   was lost; a stop with none open means its start was lost.
// - A lost end is bounded by the first/last HK sample in experiment mode carrying the id, inside
//   the window the data allow: from the nearest EXPERIMENT event of any other experiment (or the
//   pass start / end when there is none) to the known end. Without such HK the window's edge
//   itself is the bound. Ids seen only in HK (both events lost) are listed with kind 0 from
//   their runs of consecutive HK samples.
// - A command belongs to the experiment whose [start, stop] holds its TAI (an end bounded by a
//   neighbour's event excludes that instant, which belongs to the neighbour). A command outside
//   every experiment is not listed.
std::vector<Experiment> derive_experiments(ExperimentInputs inputs);

}  // namespace aosat::products
