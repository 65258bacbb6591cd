// The results later stages stored in a pass product (/reconstruct, /twin/<id>/<run>, /anomalies),
// read once and turned into the samples their daemons publish live (aosat-reconstructd,
// aosat-twind, aosat-checkd), each at the TAI instant it describes, so that a playback can merge
// them into its timeline. Private to services/playback.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "aosat/dds/topics.hpp"
#include "aosat/products/anomalies.hpp"
#include "aosat/products/reconstruct_product.hpp"
#include "aosat/products/twin_match.hpp"

namespace aosat::playback {

// One laser profile on the BedProfile topic's uniform grid along the sheet.
struct BedSample {
  std::uint8_t laser = 1;
  std::int64_t t_tai_ns = 0;
  std::uint32_t image_no = 0;
  float s0_m = 0, ds_m = 0;
  std::vector<float> height_m;
};

struct TrackSample {
  std::uint8_t camera = 0;
  std::uint32_t track_id = 0;
  std::vector<aosat_topics_TrackPoint> points;  // in stored row order
};

// One TwinObservable as aosat-twind publishes it: a channel of a matched series at one time.
struct ObservableSample {
  std::string name;  // series name, "name[channel]" for a channel of a multi-channel series
  std::int64_t t_tai_ns = 0;
  double observed = 0, twin = 0, sigma = 0;
  std::string unit;
};

struct TwinRunEnd {
  std::uint32_t experiment_id = 0;
  std::string run_name, preset;
  std::uint64_t observables = 0;
  double chi2_per_dof = 0, rms_residual = 0, wall_time_s = 0;
  std::string message;
};

// What one entry of the results timeline publishes.
enum class ResultKind { kSpin, kTrack, kBed, kObservable, kTwinRunEnd, kAnomaly };
struct ResultEvent {
  std::int64_t t_tai_ns = 0;
  ResultKind kind = ResultKind::kSpin;
  std::size_t index = 0;  // into the table of its kind
};

struct StoredResults {
  std::optional<products::ReconstructTables> reconstruct;
  std::vector<BedSample> beds;
  std::vector<TrackSample> tracks;
  std::vector<ObservableSample> observables;
  std::vector<TwinRunEnd> twin_runs;
  std::vector<products::Anomaly> anomalies;
  std::vector<ResultEvent> events;  // in TAI order (stable: a run's end after its observables)
};

// Reads the results of the product (ProductError naming it when a stored table is unreadable).
// Absent groups give empty tables: a pass that was never reconstructed, twinned or checked.
StoredResults read_stored_results(const std::filesystem::path& product);

// A laser profile's points (n, 3) in B resampled onto n points evenly spaced along the sheet
// between its first and last point, linear in between (as the live daemon's z_at): laser 1 lies
// in the plane x = 0 (s = y), laser 2 in y = 0 (s = x), docs/reconstruct.md 3.
BedSample bed_sample(const products::ProfilePoints& profile);

}  // namespace aosat::playback
