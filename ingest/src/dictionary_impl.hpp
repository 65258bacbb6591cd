// Private: the parsed form of the telemetry dictionary that the decoder walks. Shared by
// telemetry_dictionary.cpp (builds it) and telemetry_decoder.cpp (decodes by it).
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "aosat/ingest/telemetry.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"

namespace aosat::ingest {

enum class PacketKind : std::uint8_t { kRecord, kSampled, kArray, kTagged, kImage };

std::size_t scalar_width(ScalarType type);

struct PacketDef {
  std::uint16_t apid = 0;
  std::string name;
  PacketKind kind = PacketKind::kRecord;
  std::vector<FieldDef> fields;    // record: all; sampled/array: per element; image: header
  std::optional<FieldDef> count;   // sampled, array
  std::optional<FieldDef> period;  // sampled (microseconds)
  std::vector<FieldDef> header;    // array: fields after the count, before the elements
  std::uint32_t length = 0;        // array: elements per packet
  std::optional<FieldDef> tag;     // tagged
  std::map<std::uint8_t, std::size_t> cases;  // tagged: tag value -> stream index
  std::size_t stream = 0;                     // record/sampled/array: stream index
  bool time_correlation = false;              // TIMECORR: feeds the fit
  std::uint32_t max_segment_bytes = 4096;     // image
  std::size_t element_bytes = 0;              // bytes of one element / one record of `fields`
};

struct TelemetryDictionary::Impl {
  std::vector<StreamDef> streams;
  std::vector<PacketDef> packets;
  std::map<std::uint16_t, std::size_t> by_apid;  // -> packets index
  std::optional<StreamDef> image_header;
  TimeCorrelationSettings time;
};

}  // namespace aosat::ingest

namespace aosat::ingest {

// Big-endian raw value of a field element at p (telemetry_decoder.cpp).
FieldValue read_value(ScalarType type, const std::uint8_t* p);
double as_double(const FieldValue& v);
std::uint64_t as_u64(const FieldValue& v);
bool in_range(const FieldDef& f, const FieldValue& v);
std::string describe_range(const FieldDef& f, const FieldValue& v);

}  // namespace aosat::ingest
