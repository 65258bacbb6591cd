// The console's picture of the pass it shows (aosat-consoled, docs/console.md), kept in memory
// with a fixed bound: every stream is a ring of its newest samples, images a ring per camera,
// events, anomalies, tracks and statistics rings of their own, so memory depends on the
// configured capacities and never on the length of a pass. Thread-safe: the DDS side adds, the
// HTTP side reads views (JSON) under one mutex. Knows nothing of DDS or HTTP: the daemon hands
// it plain data (ingest types, products::Anomaly) and serves what it returns.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/telemetry.hpp"
#include "aosat/products/anomalies.hpp"

namespace aosat::console {

struct Capacities {
  // Values (samples x columns) kept per stream: SKIN (426 columns) keeps fewer samples than
  // HK, both about the same memory (4 bytes a value).
  std::size_t values_per_stream = 250000;
  std::size_t min_samples_per_stream = 64;
  std::size_t images_per_camera = 8;
  std::size_t events = 2000;
  std::size_t anomalies = 1000;
  std::size_t tracks_per_camera = 256;
  std::size_t points_per_track = 64;
  std::size_t stats_history = 3600;
  std::size_t coverage_bins = 7200;  // 1 s bins of TAI with a sample count each
  std::size_t twin_series = 512;     // TwinObservable names (a taxel channel is one name)
  std::size_t points_per_twin_series = 8192;
  std::size_t twin_runs = 64;
  std::size_t bed_profiles = 64;
};

// A view or request that cannot be served: the HTTP status and the message for the operator.
struct ViewError {
  int status;
  std::string message;
};

// Where a playback stands (IDL ReplayStatus as plain data).
struct ReplayState {
  std::uint32_t pass_id = 0;
  std::string source_pass;
  std::string state;  // playing, paused, finished, stopped
  bool arrival_order = false;
  double speed = 1.0;
  std::int64_t from_ns = 0, to_ns = 0, cursor_ns = 0;
  std::uint64_t delivered = 0, total = 0, last_command_id = 0;
  std::uint32_t rounds = 0;
  std::int64_t t_utc_ns = 0;
};

// One grain track of the camera pipeline (IDL GrainTrack), image coordinates only.
struct TrackView {
  std::uint8_t camera = 0;
  std::uint32_t track_id = 0;
  float diameter_m = 0;
  std::vector<std::int64_t> t_tai_ns;
  std::vector<float> u_px, v_px;
};

// One TwinObservable (IDL): a quantity measured in flight and the DEM twin's value of it at the
// same TAI time, as aosat-twind publishes them (docs/twin_replay.md): "pen_force" (N),
// "pen_extension" (m), "bed_height" (m), and per taxel "taxel_normal_force[<index>]" (N) where a
// twin publishes taxels.
struct TwinSample {
  std::string name;
  std::int64_t t_tai_ns = 0;
  double observed = 0, twin = 0, sigma = 0;  // sigma: observed noise and ensemble scatter
  std::string unit;
};

// The end of one twin replay (IDL TwinRunStatus).
struct TwinRunView {
  std::uint32_t experiment_id = 0;
  std::string run_name, preset, message;
  bool ok = false;
  std::uint64_t observables = 0;
  double chi2_per_dof = 0, rms_residual = 0;
};

// One laser bed profile (IDL BedProfile): height z_B at s0_m + i ds_m along the sheet (laser 1:
// plane x = 0, s = y; laser 2: plane y = 0, s = x); NaN where the line was not seen.
struct BedProfileView {
  int laser = 1;
  std::int64_t t_tai_ns = 0;
  std::uint32_t image_no = 0;
  double s0_m = 0, ds_m = 0;
  std::vector<float> height_m;
};

// Where one taxel of the tactile skin sits (geometry::Laboratory, ICD section 5), chamber frame B.
struct TaxelSite {
  int index = 0;
  std::string surface;  // "floor", "-Y wall", ...
  double x_m = 0, y_m = 0, z_m = 0;
};

// An anomaly as the console lists it: the checks' record (catalogue or DDS) with its
// acknowledgement.
struct AnomalyView {
  products::Anomaly anomaly;
  bool acknowledged = false;
  std::string acknowledged_by;
  std::string origin;  // "catalogue" or "dds"
};

class ConsoleModel {
 public:
  ConsoleModel(std::vector<ingest::StreamDef> streams, Capacities capacities);

  // ---- from the daemon (DDS side) ----
  // A new pass id clears everything pass-specific (telemetry, images, events, statistics).
  void add_sample(const ingest::StreamDef& def, const ingest::Sample& sample, std::uint32_t pass_id,
                  std::int64_t published_utc_ns, std::int64_t received_utc_ns);
  void add_image(const ingest::DecodedImage& image, std::uint32_t pass_id,
                 std::int64_t published_utc_ns);
  void set_stats(const ingest::DecodeStats& stats, std::uint32_t pass_id, bool pass_complete,
                 std::int64_t t_utc_ns);
  void set_time_correlation(const ingest::TimeCorrelation& fit, std::uint32_t pass_id);
  // A playback's status; a cursor that moved back (seek, loop) clears that pass's telemetry so
  // plots never hold two copies of the same time.
  void set_replay(const ReplayState& state);
  void add_track(const TrackView& track);
  void add_dds_anomaly(const products::Anomaly& anomaly);
  // The catalogue's anomalies of the pass shown (replaces the earlier catalogue rows).
  void set_catalogue_anomalies(const std::vector<AnomalyView>& rows, const std::string& error);
  void mark_acknowledged(const std::string& id, const std::string& by);
  void set_samples_lost(std::uint64_t lost);
  // Samples of another pass id than the one shown are dropped (the twin of a pass comes with
  // its own pass id: live, the ingest daemon's; in a replay, the playback's).
  void add_twin_sample(const TwinSample& sample, std::uint32_t pass_id);
  void add_twin_run(const TwinRunView& run, std::uint32_t pass_id);
  void add_bed_profile(const BedProfileView& profile, std::uint32_t pass_id);
  void set_taxel_layout(std::vector<TaxelSite> sites);

  // ---- views (HTTP side) ----
  nlohmann::json summary() const;
  nlohmann::json streams() const;
  // Samples of one stream: the named columns (all when empty) in [from, to] TAI ns, at most
  // max_points rows (evenly strided when there are more). 404 for an unknown stream or column.
  nlohmann::json samples(const std::string& stream, const std::vector<std::string>& columns,
                         std::optional<std::int64_t> from_ns, std::optional<std::int64_t> to_ns,
                         std::size_t max_points) const;
  nlohmann::json timeline() const;
  nlohmann::json images() const;
  nlohmann::json tracks(std::optional<int> camera) const;
  nlohmann::json anomalies() const;
  // Telemetry against twin with residuals (observed - twin): every twin series held, the
  // penetrometer's force against depth (pen_force joined with pen_extension at equal times),
  // and the twin runs. experiment: only the span of that experiment (EVENT_EXPERIMENT start to
  // stop); 404 when the console has not seen it.
  nlohmann::json twin(std::optional<std::uint32_t> experiment) const;
  // The SKIN scan nearest at_tai_ns (the newest when absent) over the taxel layout: each
  // taxel's normal force fn x scale_un, and the twin's (taxel_normal_force[<index>]) at the
  // nearest twin time where a twin published it.
  nlohmann::json taxels(std::optional<std::int64_t> at_tai_ns) const;
  // The newest bed profiles (laser 1 or 2, or both), oldest first.
  nlohmann::json bed_profiles(std::optional<int> laser) const;
  bool has_anomaly(const std::string& id) const;
  std::optional<ReplayState> replay(std::optional<std::uint32_t> pass_id) const;
  // The stored bytes of an image as PNG (raw mono8 and JPEG re-encoded, PNG as downlinked);
  // camera -1 or image_no -1: the newest. 404 when not (or no longer) held.
  std::vector<std::uint8_t> image_png(int camera, std::int64_t image_no) const;

  // Incremental update for one live client: samples of the subscribed streams with a sequence
  // number above last_seq[stream] (updated), plus what changed in the rest since `version`.
  struct Cursor {
    std::map<std::string, std::uint64_t> last_seq;
    std::uint64_t images_seq = 0, events_seq = 0, anomalies_version = 0;
    std::uint64_t twin_version = 0, profiles_version = 0, tracks_version = 0;
  };
  nlohmann::json live_update(const std::vector<std::string>& subscribed, Cursor& cursor,
                             std::size_t max_rows_per_stream) const;
  bool knows_stream(const std::string& name) const;
  std::vector<std::string> stream_names() const;

  // Bytes held in the rings (for the load test and the health counters).
  std::size_t bytes_held() const;
  std::uint64_t samples_received() const;
  std::uint64_t images_received() const;

  struct Impl;

 private:
  mutable std::mutex mutex_;
  std::unique_ptr<Impl> impl_;

 public:
  ~ConsoleModel();
};

}  // namespace aosat::console
