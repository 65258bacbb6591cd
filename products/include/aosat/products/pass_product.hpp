// The HDF5 pass product: one file per pass holding every decoded sample, event, image, the time
// correlation and the losses. Layout: docs/products.md.
//
// Crash safety (../shared/STACK.md, HDF5 1.10 facts): while the pass runs the file is written in
// SWMR mode (libver latest): every group and dataset is created up front, rows are appended in
// arrival order and flush() makes them durable against a killed process; counts returned by
// flush() are what the product is guaranteed to hold. A killed writer leaves the superblock's
// "open for write" flag set: a normal open then fails, a SWMR read open (open_read below) works,
// and the root attribute complete = 0. finish() writes the final layout (streams sorted by
// generation time, one dataset per image) to a temporary file and renames it over the staging
// file, so a crash during finish() still leaves the staging product intact.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/telemetry.hpp"
#include "aosat/products/experiments.hpp"

namespace aosat::products {

class ProductError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// TAI epoch of every *_tai_ns value (ICD section 4, APID 0x070).
inline constexpr const char* kTaiEpoch = "2000-01-01T12:00:00 TAI";
inline constexpr int kFormatVersion = 1;
// Cameras of the laboratory (ICD section 5): /images/cam0 .. cam3.
inline constexpr int kCameraCount = 4;
// The rejection log keeps the first kMaxRejectionLog rejections; all are counted in /losses.
inline constexpr std::size_t kMaxRejectionLog = 10000;
inline constexpr std::size_t kRejectionContextBytes = 160;

struct PassInfo {
  std::string pass_id;                // e.g. "AOSAT-20270314T101500"
  std::string station;                // ground station name
  std::string software_version;       // of the ingest that wrote it
  std::string dictionary;             // telemetry dictionary used (name or path)
  std::int64_t tai_minus_utc_s = 37;  // ICD section 4: configuration, not code
};

// What flush() guarantees is on disk.
struct WrittenCounts {
  std::uint64_t samples = 0;  // over all streams
  std::uint64_t images = 0;
  std::uint64_t rejections_logged = 0;
  std::map<std::string, std::uint64_t> samples_by_stream;
};

class PassProduct {
 public:
  // Creates (truncates) the file, with one group per dictionary stream, and enters SWMR mode.
  // Throws ProductError naming the path.
  // image_header_fields: the dictionary's image header (TelemetryDictionary::image_header());
  // their min/max go on the /images/cam<N> columns as dictionary_min/max, as a stream's do.
  PassProduct(const std::filesystem::path& path, const PassInfo& info,
              const std::vector<ingest::StreamDef>& streams,
              const std::vector<ingest::FieldDef>& image_header_fields = {});
  ~PassProduct();  // without finish(): flushes, leaves an incomplete product
  PassProduct(const PassProduct&) = delete;
  PassProduct& operator=(const PassProduct&) = delete;

  // Buffers in memory; written by flush() (or automatically once buffers grow large).
  // A sample of a stream not in the dictionary given at creation throws ProductError.
  void add_sample(const ingest::StreamDef& stream, const ingest::Sample& sample);
  void add_image(const ingest::DecodedImage& image);
  void add_rejection(ingest::RejectCause cause, const std::string& context, std::int64_t t_ert_ns);
  void set_time_correlation(const ingest::TimeCorrelation& fit);
  // Cumulative counters (link + application layer), written as /losses at each flush.
  void set_stats(const ingest::DecodeStats& stats);

  // Writes everything buffered and flushes the file (H5Fflush): after return the counts are
  // readable from the file even if this process is killed.
  WrittenCounts flush();
  const WrittenCounts& written() const;

  // Final layout, sorted by TAI, complete = 1, with the experiments table (/experiments, derived
  // from the final event and HK rows by derive_experiments). No add_* afterwards.
  void finish();

  const std::filesystem::path& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ---- Reading (aosat info, catalogue, tests) -------------------------------------------------

struct StreamSummary {
  std::string name;
  std::string group;  // "/telemetry/IMU_A"
  std::uint16_t apid = 0;
  std::uint64_t samples = 0;
  std::uint64_t packets = 0;  // distinct (vc, ERT, sequence count) triples
  std::int64_t first_tai_ns = 0;
  std::int64_t last_tai_ns = 0;
};

struct ProductSummary {
  std::string path;
  bool complete = false;
  bool opened_swmr = false;  // a crashed writer left the file flagged: read via SWMR
  std::string pass_id, station, software_version, dictionary;
  std::int64_t tai_minus_utc_s = 37;
  std::int64_t start_tai_ns = 0, stop_tai_ns = 0;  // coverage of sample/image TAI (0 if none)
  std::vector<StreamSummary> streams;              // only streams with samples
  std::uint64_t images = 0;
  std::map<int, std::uint64_t> images_by_camera;
  std::uint16_t image_apid = 0x060;
  std::map<std::string, std::uint64_t> rejected_by_cause;  // every cause, zero included
  std::map<std::string, std::uint64_t> link_counters;      // DecodeStats link/app counters
  std::uint64_t rejections_logged = 0;
  std::uint64_t time_correlation_segments = 0;
  // The experiments of the pass: the /experiments table of a finished product; derived from its
  // streams when the product has none (an unfinished pass, or one written before the table).
  std::vector<Experiment> experiments;
  bool experiments_stored = false;  // read from /experiments (false: derived now)
  std::uint64_t samples_total() const;
};

// Opens read-only; falls back to a SWMR read open when a killed writer left the file flagged.
// Throws ProductError ("cannot open product 'x.h5': ...") when it is not a readable product.
ProductSummary read_summary(const std::filesystem::path& path);

// Only the experiments (read_summary(path).experiments, with experiments_stored in *stored).
std::vector<Experiment> read_experiments(const std::filesystem::path& path, bool* stored = nullptr);

}  // namespace aosat::products
