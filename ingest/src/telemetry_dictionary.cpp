// Telemetry dictionary reader: configs/telemetry_dictionary.toml -> streams and packet layouts.
// Format: docs/telemetry.md. Every error names file, line and key (aosat::config::Table).
#include <fstream>
#include <set>
#include <sstream>

#include "aosat/common/toml_config.hpp"
#include "dictionary_impl.hpp"

namespace aosat::embedded {
extern const char* const telemetry_dictionary_toml;
}

namespace aosat::ingest {

using config::ConfigError;
using config::Table;

std::size_t scalar_width(ScalarType type) {
  switch (type) {
    case ScalarType::kU8:
    case ScalarType::kI8:
      return 1;
    case ScalarType::kU16:
    case ScalarType::kI16:
      return 2;
    case ScalarType::kU32:
    case ScalarType::kI32:
    case ScalarType::kF32:
      return 4;
    case ScalarType::kU64:
    case ScalarType::kI64:
    case ScalarType::kF64:
      return 8;
  }
  return 0;
}

namespace {

std::optional<ScalarType> parse_type(const std::string& s) {
  static const std::map<std::string, ScalarType> types = {
      {"u8", ScalarType::kU8},   {"u16", ScalarType::kU16}, {"u32", ScalarType::kU32},
      {"u64", ScalarType::kU64}, {"i8", ScalarType::kI8},   {"i16", ScalarType::kI16},
      {"i32", ScalarType::kI32}, {"i64", ScalarType::kI64}, {"f32", ScalarType::kF32},
      {"f64", ScalarType::kF64}};
  auto it = types.find(s);
  if (it == types.end()) return std::nullopt;
  return it->second;
}

FieldDef read_field(const Table& t) {
  t.allow_only({"name", "type", "count", "unit", "scale", "min", "max", "description"});
  FieldDef f;
  f.name = t.string("name");
  if (f.name.empty()) t.fail("name", "field name must not be empty");
  auto type = parse_type(t.string("type"));
  if (!type) t.fail("type", "unknown type '" + t.string("type") + "' (u8..u64, i8..i64, f32, f64)");
  f.type = *type;
  const std::int64_t count = t.integer_or("count", 1);
  if (count < 1 || count > 65535) t.fail("count", "array count must be in [1, 65535]");
  f.count = static_cast<std::uint32_t>(count);
  f.unit = t.string_or("unit", "1");
  f.scale = t.number_or("scale", 1.0);
  if (t.has("min")) f.min = t.number("min");
  if (t.has("max")) f.max = t.number("max");
  if (f.min && f.max && *f.min > *f.max) t.fail("max", "max is below min");
  f.description = t.string_or("description", "");
  return f;
}

std::vector<FieldDef> read_fields(const Table& packet, std::string_view key, bool required) {
  if (!packet.has(key)) {
    if (required) packet.fail(key, "required key is missing");
    return {};
  }
  std::vector<FieldDef> out;
  std::set<std::string> names;
  for (const auto& ft : packet.array_of_tables(key)) {
    FieldDef f = read_field(ft);
    if (!names.insert(f.name).second) ft.fail("name", "duplicate field name '" + f.name + "'");
    out.push_back(std::move(f));
  }
  if (required && out.empty()) packet.fail(key, "at least one field is required");
  return out;
}

FieldDef read_scalar_field(const Table& packet, std::string_view key, bool integer_only) {
  FieldDef f = read_field(packet.sub(key));
  if (f.count != 1) packet.fail(key, "must be a single value (no count)");
  if (integer_only && (f.type == ScalarType::kF32 || f.type == ScalarType::kF64))
    packet.fail(key, "must be an unsigned integer type");
  return f;
}

std::size_t bytes_of(const std::vector<FieldDef>& fields) {
  std::size_t n = 0;
  for (const auto& f : fields) n += scalar_width(f.type) * f.count;
  return n;
}

void require_names(const Table& packet, const std::vector<FieldDef>& fields,
                   std::initializer_list<std::string_view> names, std::string_view key) {
  for (auto name : names) {
    bool found = false;
    for (const auto& f : fields) found = found || f.name == name;
    if (!found) packet.fail(key, "needs a field named '" + std::string(name) + "'");
  }
}

}  // namespace

TelemetryDictionary TelemetryDictionary::parse(const std::string& toml_text,
                                               const std::string& source_name) {
  const toml::table root = config::parse(toml_text, source_name);
  const Table top(root, source_name);
  top.allow_only({"time", "packet"});
  auto impl = std::make_shared<Impl>();

  if (auto time = top.sub_if("time")) {
    time->allow_only(
        {"tai_minus_utc_s", "clock_jump_threshold_s", "clock_jump_sigma", "max_drift_ppm"});
    impl->time.tai_minus_utc_ns =
        static_cast<std::int64_t>(time->number_in("tai_minus_utc_s", 0.0, 100.0) * 1e9);
    impl->time.jump_threshold_ns =
        time->number_in_or("clock_jump_threshold_s", 1e-7, 1e3, 2e-4) * 1e9;
    impl->time.jump_sigma = time->number_in_or("clock_jump_sigma", 1.0, 1e6, 10.0);
    impl->time.max_drift_ppm = time->number_in_or("max_drift_ppm", 0.0, 1e5, 50.0);
  } else {
    top.fail("time", "required table [time] (tai_minus_utc_s) is missing");
  }

  const auto packets = top.array_of_tables("packet");
  if (packets.empty()) top.fail("packet", "no [[packet]] declared");
  std::set<std::string> stream_names;
  auto add_stream = [&](const Table& where, StreamDef s) {
    if (!stream_names.insert(s.name).second)
      where.fail("name", "duplicate stream name '" + s.name + "'");
    impl->streams.push_back(std::move(s));
    return impl->streams.size() - 1;
  };

  for (const auto& pt : packets) {
    pt.allow_only({"apid", "name", "kind", "description", "fields", "count", "period", "length",
                   "header", "tag", "case", "time_correlation", "max_segment_bytes"});
    PacketDef p;
    const std::int64_t apid = pt.integer("apid");
    if (apid < 0 || apid >= 0x7FF) pt.fail("apid", "APID must be in [0, 0x7FE] (0x7FF is idle)");
    p.apid = static_cast<std::uint16_t>(apid);
    if (impl->by_apid.count(p.apid)) pt.fail("apid", "APID declared twice");
    p.name = pt.string("name");
    if (p.name.empty()) pt.fail("name", "packet name must not be empty");
    const std::string kind = pt.string("kind");
    auto reject_keys = [&](std::initializer_list<std::string_view> keys) {
      for (auto k : keys)
        if (pt.has(k)) pt.fail(k, "not allowed for kind '" + kind + "'");
    };
    p.time_correlation = pt.boolean_or("time_correlation", false);

    if (kind == "record") {
      reject_keys({"count", "period", "length", "header", "tag", "case", "max_segment_bytes"});
      p.kind = PacketKind::kRecord;
      p.fields = read_fields(pt, "fields", true);
      p.element_bytes = bytes_of(p.fields);
      p.stream = add_stream(pt, StreamDef{p.name, p.apid, std::nullopt, p.fields});
    } else if (kind == "sampled") {
      reject_keys({"length", "header", "tag", "case", "max_segment_bytes"});
      p.kind = PacketKind::kSampled;
      p.count = read_scalar_field(pt, "count", true);
      if (!p.count->max) pt.fail("count", "needs max (the most samples a packet may hold)");
      p.period = read_scalar_field(pt, "period", true);
      p.fields = read_fields(pt, "fields", true);
      p.element_bytes = bytes_of(p.fields);
      p.stream = add_stream(pt, StreamDef{p.name, p.apid, std::nullopt, p.fields});
    } else if (kind == "array") {
      reject_keys({"period", "tag", "case", "max_segment_bytes"});
      p.kind = PacketKind::kArray;
      p.count = read_scalar_field(pt, "count", true);
      const std::int64_t length = pt.integer("length");
      if (length < 1 || length > 65535) pt.fail("length", "must be in [1, 65535]");
      p.length = static_cast<std::uint32_t>(length);
      p.header = read_fields(pt, "header", false);
      p.fields = read_fields(pt, "fields", true);
      for (const auto& f : p.fields)
        if (f.count != 1) pt.fail("fields", "array element fields are scalars ('" + f.name + "')");
      p.element_bytes = bytes_of(p.fields);
      // The sample: count, header, then each element field as a length-long array.
      StreamDef s{p.name, p.apid, std::nullopt, {}};
      s.fields.push_back(*p.count);
      for (const auto& f : p.header) s.fields.push_back(f);
      for (auto f : p.fields) {
        f.count = p.length;
        s.fields.push_back(std::move(f));
      }
      p.stream = add_stream(pt, std::move(s));
    } else if (kind == "tagged") {
      reject_keys({"count", "period", "length", "header", "fields", "max_segment_bytes"});
      p.kind = PacketKind::kTagged;
      p.tag = read_scalar_field(pt, "tag", true);
      if (p.tag->type != ScalarType::kU8) pt.fail("tag", "the tag must be a u8");
      const auto cases = pt.array_of_tables("case");
      if (cases.empty()) pt.fail("case", "a tagged packet needs at least one [[packet.case]]");
      for (const auto& ct : cases) {
        ct.allow_only({"tag", "name", "fields", "description"});
        const std::int64_t tag = ct.integer("tag");
        if (tag < 0 || tag > 255) ct.fail("tag", "must be in [0, 255]");
        if (p.cases.count(static_cast<std::uint8_t>(tag))) ct.fail("tag", "tag declared twice");
        const std::string cname = ct.string("name");
        if (cname.empty()) ct.fail("name", "case name must not be empty");
        StreamDef s{p.name + "_" + cname, p.apid, static_cast<std::uint8_t>(tag),
                    read_fields(ct, "fields", false)};
        p.cases[static_cast<std::uint8_t>(tag)] = add_stream(ct, std::move(s));
      }
    } else if (kind == "image") {
      reject_keys({"count", "period", "length", "header", "tag", "case"});
      p.kind = PacketKind::kImage;
      p.fields = read_fields(pt, "fields", true);
      require_names(pt, p.fields,
                    {"camera", "image_no", "exposure_us", "illumination", "encoding", "width",
                     "height", "total_bytes"},
                    "fields");
      for (const auto& f : p.fields)
        if (f.count != 1 || f.type == ScalarType::kF32 || f.type == ScalarType::kF64)
          pt.fail("fields", "image header fields are integer scalars ('" + f.name + "')");
      const std::int64_t max_seg = pt.integer_or("max_segment_bytes", 4096);
      if (max_seg < 1 || max_seg > 65535 - 64)
        pt.fail("max_segment_bytes", "must be in [1, 65471]");
      p.max_segment_bytes = static_cast<std::uint32_t>(max_seg);
      p.element_bytes = bytes_of(p.fields);
      if (impl->image_header) pt.fail("kind", "only one image APID is supported");
      impl->image_header = StreamDef{p.name, p.apid, std::nullopt, p.fields};
    } else {
      pt.fail("kind", "unknown kind '" + kind + "' (record, sampled, array, tagged, image)");
    }
    if (p.time_correlation) {
      if (p.kind != PacketKind::kRecord) pt.fail("time_correlation", "only for kind 'record'");
      require_names(pt, p.fields, {"tai_ns", "sclk_coarse", "sclk_fine"}, "fields");
    }
    impl->by_apid[p.apid] = impl->packets.size();
    impl->packets.push_back(std::move(p));
  }
  TelemetryDictionary d;
  d.impl = std::move(impl);
  return d;
}

TelemetryDictionary TelemetryDictionary::load(const std::filesystem::path& toml_file) {
  std::ifstream in(toml_file, std::ios::binary);
  if (!in) throw ConfigError(toml_file.string() + ": cannot open telemetry dictionary");
  std::ostringstream text;
  text << in.rdbuf();
  return parse(text.str(), toml_file.string());
}

TelemetryDictionary TelemetryDictionary::embedded_default() {
  static const TelemetryDictionary d =
      parse(embedded::telemetry_dictionary_toml, "configs/telemetry_dictionary.toml (embedded)");
  return d;
}

const std::vector<StreamDef>& TelemetryDictionary::streams() const {
  return impl->streams;
}

const StreamDef* TelemetryDictionary::find_stream(const std::string& name) const {
  for (const auto& s : impl->streams)
    if (s.name == name) return &s;
  return nullptr;
}

const StreamDef* TelemetryDictionary::find_stream(std::uint16_t apid,
                                                  std::optional<std::uint8_t> tag) const {
  for (const auto& s : impl->streams)
    if (s.apid == apid && s.tag == tag) return &s;
  return nullptr;
}

const StreamDef* TelemetryDictionary::image_header() const {
  return impl->image_header ? &*impl->image_header : nullptr;
}

bool TelemetryDictionary::knows_apid(std::uint16_t apid) const {
  return impl->by_apid.count(apid) != 0;
}

const TimeCorrelationSettings& TelemetryDictionary::time_settings() const {
  return impl->time;
}

}  // namespace aosat::ingest
