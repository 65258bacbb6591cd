// Typed read-back of a pass product (docs/products.md): every stored sample, image, the time
// correlation and the decode statistics as the plain ingest types PassProduct was given, so
// stages that work from a stored pass (aosat replay, later reconstruct and the twin) never read
// HDF5 by path strings. Raw values come back exactly as PassProduct::add_sample took them: the
// dictionary's integer types as int64/uint64, f32/f64 as double (the decoder's convention,
// ingest/telemetry.hpp). Finished products (sorted by TAI, one dataset per image) and incomplete
// ones (staging layout, arrival order; opened SWMR-read when a killed writer left them flagged)
// both read. The packet hash is not stored in a product: Provenance::packet_hash reads as 0.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "aosat/ingest/decode_stats.hpp"
#include "aosat/ingest/telemetry.hpp"
#include "aosat/products/pass_product.hpp"

namespace aosat::products {

// The clock a pass is walked by: generation (TAI of the sample) or arrival (ERT of its packet).
enum class PassOrder { kGeneration, kArrival };

// One stored sample or image in a walk of the pass (PassReader::timeline).
struct PassRecord {
  std::int64_t t_ns = 0;  // on the walk's clock: t_tai_ns (generation) or t_ert_ns (arrival)
  int stream = -1;        // index into PassReader::streams(); -1: an image
  std::size_t index = 0;  // row in that stream's samples(), or in images()
  bool is_image() const { return stream < 0; }
};

class PassReader {
 public:
  // Opens read-only (SWMR read when the file is flagged open-for-write) and binds every stream of
  // `dictionary` that the product holds to its group. A product column that does not match the
  // dictionary's field (missing, other type or width) is a ProductError naming file, group and
  // field. Groups of the product the dictionary lacks are listed in unknown_groups().
  PassReader(const std::filesystem::path& path, const std::vector<ingest::StreamDef>& dictionary);
  ~PassReader();
  PassReader(const PassReader&) = delete;
  PassReader& operator=(const PassReader&) = delete;

  const std::filesystem::path& path() const;
  const PassInfo& info() const;  // pass_id, station, software_version, dictionary, TAI-UTC
  bool complete() const;         // root attribute complete == 1 (finished layout)
  bool opened_swmr() const;
  const std::vector<ingest::StreamDef>& streams() const;  // dictionary streams the product holds
  const std::vector<std::string>& unknown_groups() const;

  // The rows of one stream in stored order (TAI order for a finished product, arrival order for
  // an incomplete one). Throws ProductError for an index out of range.
  std::vector<ingest::Sample> samples(std::size_t stream) const;
  // Every image of cameras 0..3, camera by camera, each in stored order.
  std::vector<ingest::DecodedImage> images() const;
  // /time_correlation/segments, with TAI - UTC from the root attribute.
  ingest::TimeCorrelation time_correlation() const;
  // /losses: counts by cause and the link counters (cumulative over the pass).
  ingest::DecodeStats stats() const;

  // Every sample of every stream and every image, sorted by the order's clock; ties keep stored
  // order, streams in streams() order, images last. `samples` and `images` are what samples()
  // and images() returned (the caller holds them: a pass is read once).
  static std::vector<PassRecord> timeline(const std::vector<std::vector<ingest::Sample>>& samples,
                                          const std::vector<ingest::DecodedImage>& images,
                                          PassOrder order);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace aosat::products
