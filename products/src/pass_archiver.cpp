#include "aosat/products/pass_archiver.hpp"

#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <tuple>

#include "aosat/products/catalogue.hpp"

namespace aosat::products {

namespace {

// CCSDS 133.0-B 4.1.3.4.3: the packet sequence count is 14 bits.
constexpr std::uint64_t kSeqModulo = 16384;

struct Range {
  std::uint64_t first, last;
};

// Holes between the smallest and largest value seen.
std::vector<Range> holes(const std::set<std::uint64_t>& seen) {
  std::vector<Range> out;
  std::optional<std::uint64_t> prev;
  for (std::uint64_t v : seen) {
    if (prev && v > *prev + 1) out.push_back({*prev + 1, v - 1});
    prev = v;
  }
  return out;
}

std::string hex_apid(std::uint16_t apid) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%03X", apid);
  return b;
}

}  // namespace

std::string dictionary_label(const std::filesystem::path& dictionary_file) {
  if (dictionary_file.empty()) return "configs/telemetry_dictionary.toml (embedded)";
  return std::filesystem::absolute(dictionary_file).lexically_normal().string();
}

struct PassArchiver::Impl final : ingest::TelemetrySink {
  ArchiveTarget target;
  PassProduct product;
  std::optional<Catalogue> catalogue;
  PassRecord record;
  std::set<std::tuple<std::string, std::uint16_t, std::uint64_t>> samples_seen;
  std::set<std::tuple<int, std::uint32_t, std::uint64_t>> images_seen;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::set<std::uint64_t>> seq_seen;
  std::set<std::uint64_t> image_numbers;
  std::optional<ingest::DecodeStats> stats;
  std::uint64_t samples = 0, images = 0, duplicates = 0;
  bool finished = false;

  Impl(const ArchiveTarget& t, const std::vector<ingest::StreamDef>& streams)
      : target(t), product(t.product, t.info, streams, t.image_header_fields) {
    record.pass_id = t.info.pass_id;
    record.station = t.info.station;
    record.product_path = std::filesystem::absolute(t.product).string();
    record.raw_path = t.raw_path;
    record.start_tai_ns = record.stop_tai_ns = t.start_tai_ns;
    record.tai_minus_utc_s = t.info.tai_minus_utc_s;
    if (!t.catalogue.empty()) {
      catalogue.emplace(t.catalogue);
      catalogue->upsert_pass(record);  // "incomplete" until finished
    }
  }

  bool add_sample(const ingest::StreamDef& def, const ingest::Sample& s) {
    if (!samples_seen.insert({def.name, s.from.sequence_count, s.sclk_ticks}).second) {
      ++duplicates;
      return false;
    }
    seq_seen[{def.apid, s.from.vc}].insert(s.from.sequence_count);
    product.add_sample(def, s);
    ++samples;
    return true;
  }
  bool add_image(const ingest::DecodedImage& img) {
    if (!images_seen.insert({img.camera, img.image_no, img.sclk_ticks}).second) {
      ++duplicates;
      return false;
    }
    image_numbers.insert(img.image_no);
    product.add_image(img);
    ++images;
    return true;
  }

  void on_sample(const ingest::StreamDef& stream, const ingest::Sample& sample) override {
    add_sample(stream, sample);
  }
  void on_image(const ingest::DecodedImage& image) override { add_image(image); }
  void on_time_correlation(const ingest::TimeCorrelation& fit) override {
    product.set_time_correlation(fit);
  }
  void on_reject(ingest::RejectCause cause, const std::string& context,
                 std::int64_t t_ert_ns) override {
    product.add_rejection(cause, context, t_ert_ns);
  }

  // Sequence counts wrap at 16384; a pass holds far fewer packets of one APID than that, so a
  // jump of more than half the range is a wrap and is unwrapped first.
  void log_holes(ArchiveResult& r) {
    for (const auto& [key, counts] : seq_seen) {
      std::set<std::uint64_t> unwrapped;
      const std::uint64_t lo = *counts.begin(), hi = *counts.rbegin();
      const bool wraps = hi - lo > kSeqModulo / 2;
      for (std::uint64_t c : counts)
        unwrapped.insert(wraps && c < kSeqModulo / 2 ? c + kSeqModulo : c);
      for (const Range& h : holes(unwrapped)) {
        const PacketHole hole{
            key.first, key.second, static_cast<std::uint16_t>(h.first % kSeqModulo),
            static_cast<std::uint16_t>(h.last % kSeqModulo), h.last - h.first + 1};
        r.missing_packets.push_back(hole);
        r.missing_packet_count += hole.count;
        product.add_rejection(ingest::RejectCause::kFrameGap,
                              "archive: APID " + hex_apid(hole.apid) + " VC " +
                                  std::to_string(hole.vc) + " packets seq " +
                                  std::to_string(hole.first_seq) + ".." +
                                  std::to_string(hole.last_seq) + " never arrived",
                              0);
      }
    }
    for (const Range& h : holes(image_numbers)) {
      r.missing_images.push_back({h.first, h.last});
      r.missing_image_count += h.last - h.first + 1;
      product.add_rejection(ingest::RejectCause::kBadLength,
                            "archive: images " + std::to_string(h.first) + ".." +
                                std::to_string(h.last) + " never arrived",
                            0);
    }
  }
};

PassArchiver::PassArchiver(const ArchiveTarget& target,
                           const std::vector<ingest::StreamDef>& streams) {
  if (target.create_parent_dirs && !target.product.parent_path().empty())
    std::filesystem::create_directories(target.product.parent_path());
  impl_ = std::make_unique<Impl>(target, streams);
}

PassArchiver::~PassArchiver() = default;

bool PassArchiver::add_sample(const ingest::StreamDef& stream, const ingest::Sample& sample) {
  return impl_->add_sample(stream, sample);
}
bool PassArchiver::add_image(const ingest::DecodedImage& image) {
  return impl_->add_image(image);
}
void PassArchiver::add_rejection(ingest::RejectCause cause, const std::string& context,
                                 std::int64_t t_ert_ns) {
  impl_->product.add_rejection(cause, context, t_ert_ns);
}
void PassArchiver::set_time_correlation(const ingest::TimeCorrelation& fit) {
  impl_->product.set_time_correlation(fit);
}
void PassArchiver::set_stats(const ingest::DecodeStats& stats) {
  impl_->stats = stats;
  impl_->product.set_stats(stats);
}
ingest::TelemetrySink& PassArchiver::sink() {
  return *impl_;
}
WrittenCounts PassArchiver::flush() {
  return impl_->product.flush();
}
std::uint64_t PassArchiver::duplicates() const {
  return impl_->duplicates;
}
const std::filesystem::path& PassArchiver::product_path() const {
  return impl_->product.path();
}

ArchiveResult PassArchiver::finish(bool stream_complete) {
  Impl& m = *impl_;
  if (m.finished)
    throw ProductError("pass archive '" + m.target.product.string() + "': finished twice");
  m.finished = true;
  ArchiveResult r;
  r.stream_complete = stream_complete;
  r.samples = m.samples;
  r.images = m.images;
  r.duplicates = m.duplicates;
  m.log_holes(r);
  if (m.stats) m.product.set_stats(*m.stats);
  m.product.flush();
  m.product.finish();
  r.summary = read_summary(m.target.product);
  if (m.catalogue) {
    PassRecord rec = m.record;
    rec.status = r.summary.complete && stream_complete ? "complete" : "incomplete";
    if (r.summary.start_tai_ns != 0 || r.summary.stop_tai_ns != 0) {
      rec.start_tai_ns = r.summary.start_tai_ns;
      rec.stop_tai_ns = r.summary.stop_tai_ns;
    }
    if (m.stats) {
      rec.bytes = m.stats->bytes_in;
      rec.frames = m.stats->frames_ok;
      rec.packets = m.stats->packets_ok;
    }
    m.catalogue->record_pass(rec, r.summary);
  }
  return r;
}

void write_missing_report(const std::filesystem::path& file, const std::string& pass_name,
                          const ArchiveResult& r, std::uint32_t ingest_restarts) {
  nlohmann::json report;
  report["pass"] = pass_name;
  report["samples_archived"] = r.samples;
  report["images_archived"] = r.images;
  report["duplicates_dropped"] = r.duplicates;
  report["ingest_restarts"] = ingest_restarts;
  report["missing_packets"] = nlohmann::json::array();
  for (const PacketHole& h : r.missing_packets) {
    report["missing_packets"].push_back({{"apid", h.apid},
                                         {"vc", h.vc},
                                         {"first_seq", h.first_seq},
                                         {"last_seq", h.last_seq},
                                         {"count", h.count}});
  }
  report["missing_images"] = nlohmann::json::array();
  for (const ImageHole& h : r.missing_images) {
    report["missing_images"].push_back(
        {{"first_image_no", h.first_image_no}, {"last_image_no", h.last_image_no}});
  }
  report["missing_packet_count"] = r.missing_packet_count;
  report["missing_image_count"] = r.missing_image_count;
  report["complete"] = r.complete();
  const std::filesystem::path tmp = file.string() + ".tmp";
  {
    std::ofstream f(tmp);
    f << report.dump(2) << "\n";
    if (!f) throw ProductError("cannot write missing report '" + file.string() + "'");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec)
    throw ProductError("cannot write missing report '" + file.string() + "': " + ec.message());
}

}  // namespace aosat::products
