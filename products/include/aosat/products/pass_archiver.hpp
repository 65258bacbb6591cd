// The one archive path of a pass: decoded samples, images, rejections with their log, the time
// correlation and the receive-chain counters in, the HDF5 pass product (pass_product.hpp) and its
// SQLite catalogue rows (catalogue.hpp) out. Both `aosat ingest` (the receive chain in process)
// and `aosat-archiverd` (the same data over DDS) archive through it, so the same pass gives the
// same product either way (h5diff-equal apart from the software_version attribute).
//
// What it adds to PassProduct:
// - identity de-duplication: a sample already archived (stream, CCSDS sequence count, SCLK) or an
//   image (camera, image number, SCLK) is dropped and counted; a DDS archiver sees re-publications
//   after an ingest restart, the in-process chain never does (ingest's DuplicateFilter);
// - what never arrived, at finish(): per (APID, VC) the holes in the packet sequence counts (the
//   spacecraft numbers every packet of an APID, CCSDS 133.0-B 4.1.3.4.3; mod 16384) and the holes
//   in the image numbers, each logged in /losses/rejections ("archive: ...") and returned;
// - the catalogue row: "incomplete" from construction, the final row (with the product's summary,
//   its experiments and APID rows) at finish().
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "aosat/ingest/telemetry_decoder.hpp"
#include "aosat/products/pass_product.hpp"

namespace aosat::products {

// The dictionary attribute of a product: the file's absolute path, or the embedded default's name
// when no file was configured. Every writer names the dictionary the same way through this.
std::string dictionary_label(const std::filesystem::path& dictionary_file);

struct ArchiveTarget {
  std::filesystem::path product;
  std::filesystem::path catalogue;  // empty: no catalogue
  PassInfo info;
  // The dictionary's image header fields (TelemetryDictionary::image_header()): their ranges go
  // on the image tables (PassProduct).
  std::vector<ingest::FieldDef> image_header_fields;
  std::string raw_path;           // raw CADU archive of the pass, for the catalogue ("" none)
  std::int64_t start_tai_ns = 0;  // catalogue start/stop while the product has no coverage
  // A daemon makes the product's folder (its config names where passes go); a command does not:
  // a mistyped output folder is an error naming the file, not a new folder.
  bool create_parent_dirs = false;
};

struct PacketHole {
  std::uint16_t apid = 0;
  std::uint8_t vc = 0;
  std::uint16_t first_seq = 0, last_seq = 0;  // mod 16384, inclusive
  std::uint64_t count = 0;
};
struct ImageHole {
  std::uint64_t first_image_no = 0, last_image_no = 0;  // inclusive
};

struct ArchiveResult {
  ProductSummary summary;
  std::uint64_t samples = 0;  // archived (distinct)
  std::uint64_t images = 0;
  std::uint64_t duplicates = 0;  // dropped by identity
  std::vector<PacketHole> missing_packets;
  std::vector<ImageHole> missing_images;
  std::uint64_t missing_packet_count = 0;
  std::uint64_t missing_image_count = 0;
  bool stream_complete = false;  // the source said the pass ended (finish's argument)
  // The source ended, the product is finished and nothing is missing.
  bool complete() const {
    return stream_complete && summary.complete && missing_packet_count == 0 &&
           missing_image_count == 0;
  }
};

class PassArchiver {
 public:
  // Creates the product (truncating it) and, when a catalogue is named, records the pass there
  // as "incomplete". Throws ProductError / CatalogueError naming the file.
  PassArchiver(const ArchiveTarget& target, const std::vector<ingest::StreamDef>& streams);
  ~PassArchiver();  // without finish(): the product is left incomplete (flushed)
  PassArchiver(const PassArchiver&) = delete;
  PassArchiver& operator=(const PassArchiver&) = delete;

  // false: already archived (same identity), dropped and counted.
  bool add_sample(const ingest::StreamDef& stream, const ingest::Sample& sample);
  bool add_image(const ingest::DecodedImage& image);
  void add_rejection(ingest::RejectCause cause, const std::string& context, std::int64_t t_ert_ns);
  void set_time_correlation(const ingest::TimeCorrelation& fit);
  void set_stats(const ingest::DecodeStats& stats);

  // The receive chain's sink: every callback goes to the add_/set_ above.
  ingest::TelemetrySink& sink();

  WrittenCounts flush();
  std::uint64_t duplicates() const;
  const std::filesystem::path& product_path() const;

  // Logs the holes, writes the final product and the catalogue row (status "complete" when the
  // product is complete and stream_complete). No add_* afterwards.
  ArchiveResult finish(bool stream_complete);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The JSON report of what never arrived (docs/dds.md "missing report"), written whole or not at
// all (temporary file renamed). Throws ProductError naming the file.
void write_missing_report(const std::filesystem::path& file, const std::string& pass_name,
                          const ArchiveResult& result, std::uint32_t ingest_restarts);

}  // namespace aosat::products
