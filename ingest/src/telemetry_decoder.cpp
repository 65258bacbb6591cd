// Application layer of the receive chain: Space Packets -> samples, events, images and the time
// correlation, walked by the telemetry dictionary (no per-packet structs). ICD sections 3-4.
// Every rejection is counted by cause and decoding goes on with the next packet.
#include "aosat/ingest/telemetry_decoder.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <sstream>

#include "dictionary_impl.hpp"
#include "image_assembler.hpp"

namespace aosat::ingest {

namespace {

std::uint64_t read_be(const std::uint8_t* p, std::size_t width) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < width; ++i) v = (v << 8) | p[i];
  return v;
}

}  // namespace

FieldValue read_value(ScalarType type, const std::uint8_t* p) {
  const std::uint64_t raw = read_be(p, scalar_width(type));
  switch (type) {
    case ScalarType::kU8:
    case ScalarType::kU16:
    case ScalarType::kU32:
    case ScalarType::kU64:
      return raw;
    case ScalarType::kI8:
      return std::int64_t{static_cast<std::int8_t>(raw)};
    case ScalarType::kI16:
      return std::int64_t{static_cast<std::int16_t>(raw)};
    case ScalarType::kI32:
      return std::int64_t{static_cast<std::int32_t>(raw)};
    case ScalarType::kI64:
      return static_cast<std::int64_t>(raw);
    case ScalarType::kF32:
      return double{std::bit_cast<float>(static_cast<std::uint32_t>(raw))};
    case ScalarType::kF64:
      return std::bit_cast<double>(raw);
  }
  return std::uint64_t{0};
}

double as_double(const FieldValue& v) {
  return std::visit([](auto x) { return static_cast<double>(x); }, v);
}

std::uint64_t as_u64(const FieldValue& v) {
  if (const auto* u = std::get_if<std::uint64_t>(&v)) return *u;
  if (const auto* i = std::get_if<std::int64_t>(&v)) return static_cast<std::uint64_t>(*i);
  return 0;
}

// Range check of one raw value (NaN fails any declared bound).
bool in_range(const FieldDef& f, const FieldValue& v) {
  if (!f.min && !f.max) return true;
  const double x = as_double(v);
  if (f.min && !(x >= *f.min)) return false;
  if (f.max && !(x <= *f.max)) return false;
  return true;
}

std::string describe_range(const FieldDef& f, const FieldValue& v) {
  std::ostringstream s;
  s << f.name << "=" << as_double(v) << " outside [";
  if (f.min)
    s << *f.min;
  else
    s << "-inf";
  s << ", ";
  if (f.max)
    s << *f.max;
  else
    s << "inf";
  s << "]";
  return s.str();
}

struct TelemetryDecoder::Impl {
  TelemetryDictionary dictionary;
  TelemetrySink& sink;
  TimeCorrelationFitter fitter;
  DuplicateFilter duplicates;
  DecodeStats stats;
  std::map<std::uint16_t, std::uint64_t> per_apid;
  ImageAssembler images;
  std::int64_t last_ert_ns = 0;  // of the last packet seen: the time of end-of-pass rejections

  Impl(TelemetryDictionary d, TelemetrySink& s)
      : dictionary(std::move(d)), sink(s), fitter(dictionary.time_settings()) {}

  struct Failure {
    RejectCause cause;
    std::string what;
  };

  void reject(RejectCause cause, const SpacePacket& p, const std::string& what) {
    ++stats.rejects(cause);
    std::ostringstream s;
    s << "APID 0x" << std::hex;
    s.width(3);
    s.fill('0');
    s << (p.bytes.size() >= 2 ? p.apid() : 0) << std::dec << " seq "
      << (p.bytes.size() >= 4 ? p.sequence_count() : 0) << " VC " << int(p.vc) << ": " << what;
    sink.on_reject(cause, s.str(), p.t_ert_ns);
  }

  std::int64_t tai(std::uint64_t sclk, std::int32_t residual_ns = 0) const {
    return fitter.fit().valid() ? fitter.fit().to_tai_ns(sclk, residual_ns) : 0;
  }

  // Reads `fields` at data[pos], appending raw values; false + failure on length, and on a value
  // outside the dictionary's min/max only for fields that decide the packet's structure (sample
  // count, array length, event type: `structural`). Any other value outside its range is kept:
  // the product flags its row (out_of_range column) and the anomaly checks report it (issue 20:
  // "kept and flagged, never dropped").
  bool read_fields(const std::vector<FieldDef>& fields, const std::uint8_t* data, std::size_t size,
                   std::size_t& pos, std::vector<FieldValue>& out, std::optional<Failure>& failure,
                   bool structural = false) {
    for (const auto& f : fields) {
      const std::size_t w = scalar_width(f.type);
      if (pos + w * f.count > size) {
        failure = Failure{RejectCause::kBadLength, "data field ends inside field '" + f.name + "'"};
        return false;
      }
      for (std::uint32_t i = 0; i < f.count; ++i) {
        FieldValue v = read_value(f.type, data + pos);
        pos += w;
        if (structural && !in_range(f, v)) {
          failure = Failure{RejectCause::kBadField, describe_range(f, v)};
          return false;
        }
        out.push_back(v);
      }
    }
    return true;
  }

  void on_packet(const SpacePacket& p) {
    last_ert_ns = p.t_ert_ns;
    if (p.bytes.size() < kPacketPrimaryHeaderBytes ||
        p.bytes.size() != kPacketPrimaryHeaderBytes + p.data_field_bytes()) {
      reject(RejectCause::kBadLength, p, "packet size disagrees with its data length field");
      return;
    }
    const std::uint16_t apid = p.apid();
    if (apid == kIdleApid) {
      ++stats.packets_idle;
      return;
    }
    auto it = dictionary.impl->by_apid.find(apid);
    if (it == dictionary.impl->by_apid.end()) {
      reject(RejectCause::kUnknownApid, p, "APID not in the telemetry dictionary");
      return;
    }
    const PacketDef& def = dictionary.impl->packets[it->second];
    if (!p.has_secondary_header()) {
      reject(RejectCause::kBadField, p, "secondary header flag is 0 (ICD 3: SCLK required)");
      return;
    }
    if (p.data_field_bytes() < kPacketSecondaryHeaderBytes) {
      reject(RejectCause::kBadLength, p, "data field shorter than the 6-byte secondary header");
      return;
    }
    const std::uint8_t* data = p.bytes.data() + kPacketPrimaryHeaderBytes;
    const std::size_t data_size = p.data_field_bytes();
    // CUC 4+2 with implied P-field 0x2E (ICD 3, CCSDS 301.0-B 3.2).
    const std::uint64_t sclk = (read_be(data, 4) << 16) | read_be(data + 4, 2);
    const std::uint64_t hash = DuplicateFilter::hash({data, data_size});
    Provenance from{p.t_ert_ns, p.vc, p.vc != kVcRealTime, p.sequence_count(), hash};

    if (def.kind == PacketKind::kImage) {
      on_image_segment(def, p, data, data_size, sclk, hash, from);
      return;
    }
    if (p.sequence_flags() != kSeqUnsegmented) {
      reject(RejectCause::kBadField, p, "segmented packet on an unsegmented APID");
      return;
    }
    const DuplicateKey key{apid, sclk, hash};
    if (duplicates.contains(key)) {
      reject(RejectCause::kDuplicate, p, "same APID, SCLK and content as an earlier packet");
      return;
    }

    std::optional<Failure> failure;
    std::vector<std::pair<std::size_t, Sample>> out;  // (stream index, sample)
    decode(def, data + kPacketSecondaryHeaderBytes, data_size - kPacketSecondaryHeaderBytes, sclk,
           from, out, failure);
    if (failure) {
      reject(failure->cause, p, def.name + ": " + failure->what);
      return;
    }
    duplicates.insert(key);
    ++stats.packets_ok;
    ++per_apid[apid];
    if (def.time_correlation && !out.empty()) add_time_point(def, out.front().second);
    for (auto& [stream, sample] : out) {
      sample.t_tai_ns = tai(sample.sclk_ticks, sample.sclk_residual_ns);
      ++stats.samples_out;
      sink.on_sample(dictionary.impl->streams[stream], sample);
    }
  }

  void add_time_point(const PacketDef& def, const Sample& s) {
    TimeCorrelationPoint pt;
    std::uint64_t coarse = 0, fine = 0;
    std::size_t i = 0;
    for (const auto& f : def.fields) {
      if (f.name == "tai_ns") pt.tai_ns = static_cast<std::int64_t>(as_u64(s.values[i]));
      if (f.name == "sclk_coarse") coarse = as_u64(s.values[i]);
      if (f.name == "sclk_fine") fine = as_u64(s.values[i]);
      i += f.count;
    }
    pt.sclk_ticks = (coarse << 16) | fine;
    fitter.add(pt);
    sink.on_time_correlation(fitter.fit());
  }

  void decode(const PacketDef& def, const std::uint8_t* d, std::size_t size, std::uint64_t sclk,
              const Provenance& from, std::vector<std::pair<std::size_t, Sample>>& out,
              std::optional<Failure>& failure) {
    std::size_t pos = 0;
    auto finish_check = [&]() {
      if (!failure && pos != size) {
        failure = Failure{RejectCause::kBadLength,
                          std::to_string(size - pos) + " bytes after the last field"};
      }
    };
    switch (def.kind) {
      case PacketKind::kRecord: {
        Sample s{sclk, 0, from, {}};
        if (read_fields(def.fields, d, size, pos, s.values, failure)) {
          out.emplace_back(def.stream, std::move(s));
        }
        finish_check();
        return;
      }
      case PacketKind::kSampled: {
        std::vector<FieldValue> hdr;
        if (!read_fields({*def.count, *def.period}, d, size, pos, hdr, failure, true)) return;
        const std::uint64_t n = as_u64(hdr[0]);
        const std::uint64_t period_us = as_u64(hdr[1]);
        if (pos + n * def.element_bytes != size) {
          failure = Failure{RejectCause::kBadLength,
                            def.count->name + "=" + std::to_string(n) + " needs " +
                                std::to_string(pos + n * def.element_bytes) +
                                " bytes after SCLK, got " + std::to_string(size)};
          return;
        }
        for (std::uint64_t i = 0; i < n; ++i) {
          // Sample i at packet time + i * period (ICD 4): named by the nearest SCLK tick, the
          // rest kept in ns (a 10 ms period is 655.36 ticks: up to 7.6 us otherwise lost).
          const std::uint64_t offset_ticks = (i * period_us * 65536 + 500000) / 1000000;
          // exact - tick, in units of 1/65536 ns, then rounded to the ns
          const std::int64_t rest = std::int64_t(i * period_us * 1000 * 65536) -
                                    std::int64_t(offset_ticks * 1000000000ull);
          const std::int64_t rest_ns =
              rest >= 0 ? (rest + 32768) / 65536 : -((-rest + 32768) / 65536);
          Sample s{sclk + offset_ticks, 0, from, {}};
          s.sclk_residual_ns = std::int32_t(rest_ns);
          if (!read_fields(def.fields, d, size, pos, s.values, failure)) return;
          out.emplace_back(def.stream, std::move(s));
        }
        finish_check();
        return;
      }
      case PacketKind::kArray: {
        Sample s{sclk, 0, from, {}};
        if (!read_fields({*def.count}, d, size, pos, s.values, failure, true)) return;
        const std::uint64_t n = as_u64(s.values[0]);
        if (n != def.length) {
          failure = Failure{RejectCause::kBadField, def.count->name + "=" + std::to_string(n) +
                                                        ", the dictionary requires " +
                                                        std::to_string(def.length)};
          return;
        }
        if (!read_fields(def.header, d, size, pos, s.values, failure)) return;
        if (pos + n * def.element_bytes != size) {
          failure =
              Failure{RejectCause::kBadLength, std::to_string(n) + " elements need " +
                                                   std::to_string(pos + n * def.element_bytes) +
                                                   " bytes, got " + std::to_string(size)};
          return;
        }
        // De-interleave: the packet holds n x {f1, f2, ...}; the sample holds f1[n], f2[n], ...
        const std::size_t base = s.values.size();
        s.values.resize(base + n * def.fields.size());
        for (std::uint64_t e = 0; e < n; ++e) {
          for (std::size_t k = 0; k < def.fields.size(); ++k) {
            const FieldDef& f = def.fields[k];
            // Kept whatever its range (flagged by the product, see read_fields).
            s.values[base + k * n + e] = read_value(f.type, d + pos);
            pos += scalar_width(f.type);
          }
        }
        out.emplace_back(def.stream, std::move(s));
        finish_check();
        return;
      }
      case PacketKind::kTagged: {
        std::vector<FieldValue> tag;
        if (!read_fields({*def.tag}, d, size, pos, tag, failure, true)) return;
        const auto it = def.cases.find(static_cast<std::uint8_t>(as_u64(tag[0])));
        if (it == def.cases.end()) {
          failure = Failure{RejectCause::kBadField,
                            "unknown " + def.tag->name + " " + std::to_string(as_u64(tag[0]))};
          return;
        }
        Sample s{sclk, 0, from, {}};
        if (read_fields(dictionary.impl->streams[it->second].fields, d, size, pos, s.values,
                        failure)) {
          out.emplace_back(it->second, std::move(s));
        }
        finish_check();
        return;
      }
      case PacketKind::kImage:
        return;  // handled by the assembler
    }
  }

  void on_image_segment(const PacketDef& def, const SpacePacket& p, const std::uint8_t* data,
                        std::size_t size, std::uint64_t sclk, std::uint64_t hash,
                        const Provenance& from) {
    ImageAssembler::Result r = images.push(def, p, data, size, sclk, hash, from);
    for (const auto& rej : r.rejects) reject(rej.cause, p, def.name + ": " + rej.what);
    if (!r.image) return;
    const DuplicateKey key{def.apid, r.image->sclk_ticks, r.content_hash};
    if (!duplicates.insert(key)) {
      reject(RejectCause::kDuplicate, p,
             def.name + " " + std::to_string(r.image->image_no) +
                 ": same SCLK and content as an earlier image");
      return;
    }
    stats.packets_ok += r.segments;
    per_apid[def.apid] += r.segments;
    ++stats.images_out;
    r.image->t_tai_ns = tai(r.image->sclk_ticks);
    r.image->from.packet_hash = r.content_hash;  // the duplicate key's hash, for archives
    sink.on_image(*r.image);
  }

  void finish() {
    for (const auto& rej : images.finish()) {
      ++stats.rejects(rej.cause);
      sink.on_reject(rej.cause, "end of pass: " + rej.what, last_ert_ns);
    }
  }
};

TelemetryDecoder::TelemetryDecoder(TelemetryDictionary dictionary, TelemetrySink& sink)
    : impl_(std::make_unique<Impl>(std::move(dictionary), sink)) {}
TelemetryDecoder::~TelemetryDecoder() = default;

void TelemetryDecoder::on_packet(const SpacePacket& packet) {
  impl_->on_packet(packet);
}
void TelemetryDecoder::finish() {
  impl_->finish();
}
const TimeCorrelation& TelemetryDecoder::time_correlation() const {
  return impl_->fitter.fit();
}
const TimeCorrelationFitter& TelemetryDecoder::time_correlation_fitter() const {
  return impl_->fitter;
}
DuplicateFilter& TelemetryDecoder::duplicate_filter() {
  return impl_->duplicates;
}
const DecodeStats& TelemetryDecoder::stats() const {
  return impl_->stats;
}
const std::map<std::uint16_t, std::uint64_t>& TelemetryDecoder::packets_per_apid() const {
  return impl_->per_apid;
}

}  // namespace aosat::ingest
