#include "aosat/dds/telemetry_bridge.hpp"

#include <algorithm>
#include <cmath>
#include <type_traits>
#include <variant>

#include "aosat/common/toml_config.hpp"

namespace aosat::dds {

using ingest::FieldDef;
using ingest::FieldValue;
using ingest::Sample;
using ingest::ScalarType;
using ingest::StreamDef;

namespace {

double as_double(const FieldValue& v) {
  return std::visit([](auto x) { return static_cast<double>(x); }, v);
}

bool is_float(ScalarType t) {
  return t == ScalarType::kF32 || t == ScalarType::kF64;
}
bool is_signed(ScalarType t) {
  return t == ScalarType::kI8 || t == ScalarType::kI16 || t == ScalarType::kI32 ||
         t == ScalarType::kI64;
}

// Raw packet value -> IDL member (physical units: raw x scale; exact for scale 1).
template <class E>
E to_member(const FieldValue& v, double scale) {
  if constexpr (std::is_floating_point_v<E>) {
    return static_cast<E>(as_double(v) * scale);
  } else if constexpr (std::is_same_v<E, bool>) {
    return as_double(v) != 0.0;
  } else {
    if (scale == 1.0) return std::visit([](auto x) { return static_cast<E>(x); }, v);
    return static_cast<E>(std::llround(as_double(v) * scale));
  }
}

// IDL member -> raw packet value of the dictionary's type (inverse of to_member).
template <class E>
FieldValue from_member(E x, const FieldDef& f) {
  if (is_float(f.type)) return static_cast<double>(x) / f.scale;
  if constexpr (std::is_floating_point_v<E>) {
    const double raw = std::round(static_cast<double>(x) / f.scale);
    if (is_signed(f.type)) return static_cast<std::int64_t>(raw);
    return static_cast<std::uint64_t>(raw);
  } else {
    if (f.scale != 1.0) {
      const double raw = std::round(static_cast<double>(x) / f.scale);
      if (is_signed(f.type)) return static_cast<std::int64_t>(raw);
      return static_cast<std::uint64_t>(raw);
    }
    if (is_signed(f.type)) return static_cast<std::int64_t>(x);
    return static_cast<std::uint64_t>(x);
  }
}

// One dictionary field bound to one IDL member (scalar or array).
template <class T>
struct Member {
  std::string field;
  std::uint32_t count = 1;
  std::function<void(T&, std::uint32_t, const FieldValue&, double)> put;
  std::function<FieldValue(const T&, std::uint32_t, const FieldDef&)> get;
};

template <class T, class M>
Member<T> bind(std::string field, M T::*m) {
  Member<T> b;
  b.field = std::move(field);
  if constexpr (std::is_array_v<M>) {
    using E = std::remove_all_extents_t<M>;
    b.count = static_cast<std::uint32_t>(std::extent_v<M>);
    b.put = [m](T& t, std::uint32_t i, const FieldValue& v, double s) {
      (t.*m)[i] = to_member<E>(v, s);
    };
    b.get = [m](const T& t, std::uint32_t i, const FieldDef& f) {
      return from_member<E>((t.*m)[i], f);
    };
  } else {
    b.put = [m](T& t, std::uint32_t, const FieldValue& v, double s) { t.*m = to_member<M>(v, s); };
    b.get = [m](const T& t, std::uint32_t, const FieldDef& f) { return from_member<M>(t.*m, f); };
  }
  return b;
}

// A field with no IDL member whose value is fixed by the IDL (SKIN n_taxels = 142).
template <class T>
Member<T> constant(std::string field, std::uint64_t value) {
  Member<T> b;
  b.field = std::move(field);
  b.put = [](T&, std::uint32_t, const FieldValue&, double) {};
  b.get = [value](const T&, std::uint32_t, const FieldDef&) { return FieldValue{value}; };
  return b;
}

template <class T>
std::vector<Member<T>> members();

// clang-format off
template <> std::vector<Member<aosat_topics_Hk>> members() {
  using T = aosat_topics_Hk;
  return {bind("mode", &T::mode), bind("experiment_id", &T::experiment_id),
          bind("battery_v", &T::battery_v), bind("battery_soc", &T::battery_soc),
          bind("temp_c", &T::temp_c), bind("spin_cmd_rpm", &T::spin_cmd_rpm),
          bind("store_used_mb", &T::store_used_mb),
          bind("packets_generated", &T::packets_generated), bind("sw_errors", &T::sw_errors)};
}
template <> std::vector<Member<aosat_topics_ImuSample>> members() {
  using T = aosat_topics_ImuSample;
  return {bind("gyro", &T::gyro_rad_s), bind("accel", &T::accel_m_s2), bind("temp_c", &T::temp_c)};
}
template <> std::vector<Member<aosat_topics_Adcs>> members() {
  using T = aosat_topics_Adcs;
  return {bind("q", &T::q_BN), bind("rate", &T::omega_BN_B_rad_s), bind("status", &T::status)};
}
template <> std::vector<Member<aosat_topics_PenSample>> members() {
  using T = aosat_topics_PenSample;
  return {bind("position_mm", &T::position_mm), bind("force_n", &T::force_n),
          bind("status", &T::status)};
}
template <> std::vector<Member<aosat_topics_Skin>> members() {
  using T = aosat_topics_Skin;
  return {constant<T>("n_taxels", aosat_topics_SKIN_TAXELS), bind("scale_un", &T::scale_un),
          bind("fn", &T::fn), bind("fs1", &T::fs1), bind("fs2", &T::fs2)};
}
template <> std::vector<Member<aosat_topics_EventVibrator>> members() {
  using T = aosat_topics_EventVibrator;
  return {bind("id", &T::id), bind("on", &T::on), bind("freq_hz", &T::freq_hz),
          bind("amplitude_um", &T::amplitude_um)};
}
template <> std::vector<Member<aosat_topics_EventGasjet>> members() {
  using T = aosat_topics_EventGasjet;
  return {bind("valve_open_ms", &T::valve_open_ms), bind("tank_pa", &T::tank_pa)};
}
template <> std::vector<Member<aosat_topics_EventBead>> members() {
  using T = aosat_topics_EventBead;
  return {bind("index", &T::index), bind("cmd_speed_mps", &T::cmd_speed_mps),
          bind("gate_speed_mps", &T::gate_speed_mps)};
}
template <> std::vector<Member<aosat_topics_EventPenCmd>> members() {
  using T = aosat_topics_EventPenCmd;
  return {bind("target_mm", &T::target_mm), bind("speed_mm_s", &T::speed_mm_s)};
}
template <> std::vector<Member<aosat_topics_EventDoor>> members() {
  using T = aosat_topics_EventDoor;
  return {bind("open", &T::open)};
}
template <> std::vector<Member<aosat_topics_EventExperiment>> members() {
  using T = aosat_topics_EventExperiment;
  return {bind("start", &T::start), bind("experiment_id", &T::experiment_id), bind("kind", &T::kind)};
}
template <> std::vector<Member<aosat_topics_EventSpinCmd>> members() {
  using T = aosat_topics_EventSpinCmd;
  return {bind("target_rpm", &T::target_rpm)};
}
template <> std::vector<Member<aosat_topics_EventLight>> members() {
  using T = aosat_topics_EventLight;
  return {bind("led_mask", &T::led_mask), bind("laser_mask", &T::laser_mask)};
}
template <> std::vector<Member<aosat_topics_TimeCorrPoint>> members() {
  using T = aosat_topics_TimeCorrPoint;
  return {bind("tai_ns", &T::tai_ns), bind("sclk_coarse", &T::sclk_coarse),
          bind("sclk_fine", &T::sclk_fine)};
}
// clang-format on

// A dictionary stream bound to an IDL type: each dictionary field at its offset in
// Sample::values, matched to a member by name; every field must be bound.
template <class T>
struct Binding {
  const StreamDef* def = nullptr;
  struct Slot {
    Member<T> member;
    const FieldDef* field;
    std::size_t offset;
  };
  std::vector<Slot> slots;

  Binding(const StreamDef& stream, const std::string& source) : def(&stream) {
    auto ms = members<T>();
    std::size_t offset = 0;
    for (const FieldDef& f : stream.fields) {
      const Member<T>* found = nullptr;
      for (const auto& m : ms) {
        if (m.field == f.name) found = &m;
      }
      if (found == nullptr) {
        throw config::ConfigError(source + ": stream " + stream.name + ": field '" + f.name +
                                  "' has no member in the IDL type (services/idl)");
      }
      if (found->count != f.count && !(found->count == 1 && f.count == 1)) {
        throw config::ConfigError(source + ": stream " + stream.name + ": field '" + f.name +
                                  "' has " + std::to_string(f.count) + " values, the IDL " +
                                  std::to_string(found->count));
      }
      slots.push_back({*found, &f, offset});
      offset += f.count;
    }
    for (const auto& m : ms) {
      bool used = false;
      for (const auto& s : slots) used = used || s.member.field == m.field;
      if (!used) {
        throw config::ConfigError(source + ": stream " + stream.name + ": the dictionary lacks '" +
                                  m.field + "' that topic needs");
      }
    }
  }

  void to_dds(const Sample& s, T& out) const {
    for (const auto& slot : slots) {
      for (std::uint32_t i = 0; i < slot.field->count; ++i) {
        slot.member.put(out, i, s.values.at(slot.offset + i), slot.field->scale);
      }
    }
  }
  void from_dds(const T& in, Sample& s) const {
    s.values.clear();
    for (const auto& slot : slots) {
      for (std::uint32_t i = 0; i < slot.field->count; ++i) {
        s.values.push_back(slot.member.get(in, i, *slot.field));
      }
    }
  }
};

void fill_meta(aosat_topics_SampleMeta& m, const StreamDef& def, const Sample& s,
               std::uint32_t pass_id, bool replay) {
  m.pass_id = pass_id;
  m.replay = replay;
  m.sclk_ticks = s.sclk_ticks;
  m.sclk_residual_ns = s.sclk_residual_ns;
  m.t_tai_ns = s.t_tai_ns;
  m.t_ert_ns = s.from.t_ert_ns;
  m.vc = s.from.vc;
  m.playback = s.from.playback;
  m.apid = def.apid;
  m.sequence_count = s.from.sequence_count;
  m.packet_hash = s.from.packet_hash;
}

void read_meta(const aosat_topics_SampleMeta& m, Sample& s) {
  s.sclk_ticks = m.sclk_ticks;
  s.sclk_residual_ns = m.sclk_residual_ns;
  s.t_tai_ns = m.t_tai_ns;
  s.from.t_ert_ns = m.t_ert_ns;
  s.from.vc = m.vc;
  s.from.playback = m.playback;
  s.from.sequence_count = m.sequence_count;
  s.from.packet_hash = m.packet_hash;
}

// Key members set from the stream (IMU id from the APID); others are dictionary fields.
template <class T>
void set_keys(T&, const StreamDef&) {}
template <>
void set_keys(aosat_topics_ImuSample& t, const StreamDef& def) {
  t.imu_id = def.name == "IMU_B" ? 1 : 0;
}

// Stream name -> topic name and type, for every stream the ICD defines.
struct StreamTopic {
  const char* stream;
  const char* topic;
};

}  // namespace

// ---- publisher -------------------------------------------------------------------------------

struct TelemetryPublisher::Impl {
  const Node& node;
  std::uint32_t pass_id;
  bool replay;
  std::string source;
  // TelemetryPublisher::set_stall_handler; how often a write timed out and was tried again.
  std::function<bool()> on_stall;
  std::uint64_t stalls = 0;
  // Per stream name: converts and writes; returns false on a write timeout.
  std::map<std::string, std::function<bool(const StreamDef&, const Sample&)>> by_stream;
  std::vector<std::shared_ptr<void>> keep;  // topics and writers, type-erased
  std::vector<std::function<bool(std::chrono::nanoseconds)>> acks;  // per writer

  // Writes; a timed-out write is tried again while the stall handler says so.
  template <class T>
  bool write(Writer<T>& w, const T& sample) {
    while (w.write(sample) != WriteResult::kOk) {
      ++stalls;
      if (!on_stall || !on_stall()) return false;
    }
    return true;
  }

  template <class T>
  void add(const ingest::TelemetryDictionary& dict, const std::string& stream,
           const std::string& topic_name) {
    const StreamDef* def = dict.find_stream(stream);
    if (def == nullptr) return;  // a dictionary without this stream: nothing to publish
    auto topic = std::make_shared<Topic<T>>(node.topic<T>(topic_name));
    auto writer = std::make_shared<Writer<T>>(node.writer(*topic));
    auto binding = std::make_shared<Binding<T>>(*def, source);
    keep.push_back(topic);
    keep.push_back(writer);
    acks.push_back([w = writer.get()](std::chrono::nanoseconds t) { return w->wait_for_acks(t); });
    const std::uint32_t pid = pass_id;
    const bool rep = replay;
    by_stream[stream] = [this, writer, binding, pid, rep](const StreamDef& d, const Sample& s) {
      T out{};
      fill_meta(out.meta, d, s, pid, rep);
      set_keys(out, d);
      binding->to_dds(s, out);
      return write(*writer, out);
    };
  }

  std::shared_ptr<Topic<aosat_topics_Image>> image_topic;
  std::shared_ptr<Writer<aosat_topics_Image>> image_writer;
  std::shared_ptr<Topic<aosat_topics_TimeCorrelation>> tc_topic;
  std::shared_ptr<Writer<aosat_topics_TimeCorrelation>> tc_writer;
  std::shared_ptr<Topic<aosat_topics_DecodeStats>> stats_topic;
  std::shared_ptr<Writer<aosat_topics_DecodeStats>> stats_writer;
  std::shared_ptr<Topic<aosat_topics_Rejection>> reject_topic;
  std::shared_ptr<Writer<aosat_topics_Rejection>> reject_writer;
  // Declared last: destroyed first, before the topics they write to.
};

TelemetryPublisher::TelemetryPublisher(const Node& node,
                                       const ingest::TelemetryDictionary& dictionary,
                                       std::uint32_t pass_id, bool replay)
    : impl_(std::make_unique<Impl>(Impl{node,
                                        pass_id,
                                        replay,
                                        "telemetry dictionary",
                                        {},
                                        0,
                                        {},
                                        {},
                                        {},
                                        {},
                                        {},
                                        {},
                                        {},
                                        {},
                                        {},
                                        {},
                                        {}})) {
  Impl& m = *impl_;
  m.add<aosat_topics_Hk>(dictionary, "HK", topic::kHk);
  m.add<aosat_topics_ImuSample>(dictionary, "IMU_A", topic::kImu);
  m.add<aosat_topics_ImuSample>(dictionary, "IMU_B", topic::kImu);
  m.add<aosat_topics_Adcs>(dictionary, "ADCS", topic::kAdcs);
  m.add<aosat_topics_PenSample>(dictionary, "PEN", topic::kPen);
  m.add<aosat_topics_Skin>(dictionary, "SKIN", topic::kSkin);
  m.add<aosat_topics_EventVibrator>(dictionary, "EVENT_VIBRATOR", topic::kEventVibrator);
  m.add<aosat_topics_EventGasjet>(dictionary, "EVENT_GASJET", topic::kEventGasjet);
  m.add<aosat_topics_EventBead>(dictionary, "EVENT_BEAD", topic::kEventBead);
  m.add<aosat_topics_EventPenCmd>(dictionary, "EVENT_PEN_CMD", topic::kEventPenCmd);
  m.add<aosat_topics_EventDoor>(dictionary, "EVENT_DOOR", topic::kEventDoor);
  m.add<aosat_topics_EventExperiment>(dictionary, "EVENT_EXPERIMENT", topic::kEventExperiment);
  m.add<aosat_topics_EventSpinCmd>(dictionary, "EVENT_SPIN_CMD", topic::kEventSpinCmd);
  m.add<aosat_topics_EventLight>(dictionary, "EVENT_LIGHT", topic::kEventLight);
  m.add<aosat_topics_TimeCorrPoint>(dictionary, "TIMECORR", topic::kTimeCorrPoint);
  m.image_topic =
      std::make_shared<Topic<aosat_topics_Image>>(node.topic<aosat_topics_Image>(topic::kImage));
  m.image_writer = std::make_shared<Writer<aosat_topics_Image>>(node.writer(*m.image_topic));
  m.tc_topic = std::make_shared<Topic<aosat_topics_TimeCorrelation>>(
      node.topic<aosat_topics_TimeCorrelation>(topic::kTimeCorrelation));
  m.tc_writer = std::make_shared<Writer<aosat_topics_TimeCorrelation>>(node.writer(*m.tc_topic));
  m.stats_topic = std::make_shared<Topic<aosat_topics_DecodeStats>>(
      node.topic<aosat_topics_DecodeStats>(topic::kDecodeStats));
  m.stats_writer = std::make_shared<Writer<aosat_topics_DecodeStats>>(node.writer(*m.stats_topic));
  m.reject_topic = std::make_shared<Topic<aosat_topics_Rejection>>(
      node.topic<aosat_topics_Rejection>(topic::kRejection));
  m.reject_writer = std::make_shared<Writer<aosat_topics_Rejection>>(node.writer(*m.reject_topic));
  m.acks.push_back([w = m.reject_writer.get()](auto t) { return w->wait_for_acks(t); });
  m.acks.push_back([w = m.image_writer.get()](auto t) { return w->wait_for_acks(t); });
  m.acks.push_back([w = m.tc_writer.get()](auto t) { return w->wait_for_acks(t); });
  m.acks.push_back([w = m.stats_writer.get()](auto t) { return w->wait_for_acks(t); });
}

void TelemetryPublisher::set_stall_handler(std::function<bool()> retry) {
  impl_->on_stall = std::move(retry);
}

std::uint64_t TelemetryPublisher::write_stalls() const {
  return impl_->stalls;
}

bool TelemetryPublisher::wait_for_acks(std::chrono::nanoseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  bool all = true;
  for (const auto& ack : impl_->acks) {
    const auto left =
        std::max(std::chrono::nanoseconds(0), std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                  deadline - std::chrono::steady_clock::now()));
    all = ack(left) && all;
  }
  return all;
}

TelemetryPublisher::~TelemetryPublisher() {
  // Writers before topics: a topic with live writers cannot be deleted.
  impl_->acks.clear();
  impl_->by_stream.clear();
  impl_->image_writer.reset();
  impl_->tc_writer.reset();
  impl_->stats_writer.reset();
  impl_->reject_writer.reset();
  for (auto it = impl_->keep.rbegin(); it != impl_->keep.rend(); ++it) it->reset();
}

void TelemetryPublisher::on_sample(const StreamDef& stream, const Sample& sample) {
  const auto it = impl_->by_stream.find(stream.name);
  if (it == impl_->by_stream.end()) {
    ++unknown_;
    return;
  }
  if (it->second(stream, sample)) {
    ++samples_;
  } else {
    ++timeouts_;
  }
}

void TelemetryPublisher::on_image(const ingest::DecodedImage& image) {
  aosat_topics_Image out{};
  out.camera = image.camera;
  out.meta.pass_id = impl_->pass_id;
  out.meta.replay = impl_->replay;
  out.meta.sclk_ticks = image.sclk_ticks;
  out.meta.t_tai_ns = image.t_tai_ns;
  out.meta.t_ert_ns = image.from.t_ert_ns;
  out.meta.vc = image.from.vc;
  out.meta.playback = image.from.playback;
  out.meta.apid = 0x060;
  out.meta.sequence_count = image.from.sequence_count;
  out.meta.packet_hash = image.from.packet_hash;
  out.image_no = image.image_no;
  out.exposure_us = image.exposure_us;
  out.illumination = image.illumination;
  out.out_of_range = image.out_of_range;
  out.encoding = image.encoding;
  out.width = image.width;
  out.height = image.height;
  // dds_write serialises the sample before returning, so lending our buffer is safe.
  out.bytes._buffer = const_cast<std::uint8_t*>(image.bytes.data());
  out.bytes._length = out.bytes._maximum = static_cast<std::uint32_t>(image.bytes.size());
  out.bytes._release = false;
  if (impl_->write(*impl_->image_writer, out)) {
    ++images_;
  } else {
    ++timeouts_;
  }
}

void TelemetryPublisher::on_time_correlation(const ingest::TimeCorrelation& fit) {
  std::vector<aosat_topics_TimeCorrelationSegment> segs;
  for (const auto& s : fit.segments) {
    segs.push_back({s.sclk0_ticks, s.tai0_ns, s.rate, s.sclk_first_ticks, s.sclk_last_ticks,
                    s.points, s.rms_residual_ns});
  }
  aosat_topics_TimeCorrelation out{};
  out.pass_id = impl_->pass_id;
  out.replay = impl_->replay;
  out.segments._buffer = segs.data();
  out.segments._length = out.segments._maximum = static_cast<std::uint32_t>(segs.size());
  out.segments._release = false;
  if (!impl_->write(*impl_->tc_writer, out)) ++timeouts_;
}

void TelemetryPublisher::on_reject(ingest::RejectCause cause, const std::string& context,
                                   std::int64_t t_ert_ns) {
  last_reject_ = std::string(ingest::reject_cause_name(cause)) + ": " + context;
  aosat_topics_Rejection out{};
  out.pass_id = impl_->pass_id;
  out.replay = impl_->replay;
  out.index = rejections_++;
  out.cause = static_cast<std::uint8_t>(cause);
  out.t_ert_ns = t_ert_ns;
  out.context = const_cast<char*>(context.c_str());  // serialised before write returns
  if (!impl_->write(*impl_->reject_writer, out)) ++timeouts_;
}

void to_dds(const ingest::DecodeStats& s, aosat_topics_DecodeStats& o) {
  o.bytes_in = s.bytes_in;
  o.bytes_skipped = s.bytes_skipped;
  o.cadus_synced = s.cadus_synced;
  o.codeblocks_clean = s.codeblocks_clean;
  o.codeblocks_corrected = s.codeblocks_corrected;
  o.rs_symbols_corrected = s.rs_symbols_corrected;
  o.frames_ok = s.frames_ok;
  o.frames_idle = s.frames_idle;
  for (std::size_t i = 0; i < 8; ++i) o.frames_per_vc[i] = s.frames_per_vc[i];
  o.frames_lost_in_gaps = s.frames_lost_in_gaps;
  o.packets_ok = s.packets_ok;
  o.packets_idle = s.packets_idle;
  o.samples_out = s.samples_out;
  o.images_out = s.images_out;
  static_assert(ingest::kRejectCauseCount == aosat_topics_REJECT_CAUSES,
                "IDL REJECT_CAUSES must equal ingest RejectCause::kCount");
  for (std::size_t i = 0; i < ingest::kRejectCauseCount; ++i) o.rejected[i] = s.rejected[i];
}

ingest::DecodeStats from_dds(const aosat_topics_DecodeStats& o) {
  ingest::DecodeStats s;
  s.bytes_in = o.bytes_in;
  s.bytes_skipped = o.bytes_skipped;
  s.cadus_synced = o.cadus_synced;
  s.codeblocks_clean = o.codeblocks_clean;
  s.codeblocks_corrected = o.codeblocks_corrected;
  s.rs_symbols_corrected = o.rs_symbols_corrected;
  s.frames_ok = o.frames_ok;
  s.frames_idle = o.frames_idle;
  for (std::size_t i = 0; i < 8; ++i) s.frames_per_vc[i] = o.frames_per_vc[i];
  s.frames_lost_in_gaps = o.frames_lost_in_gaps;
  s.packets_ok = o.packets_ok;
  s.packets_idle = o.packets_idle;
  s.samples_out = o.samples_out;
  s.images_out = o.images_out;
  for (std::size_t i = 0; i < ingest::kRejectCauseCount; ++i) s.rejected[i] = o.rejected[i];
  return s;
}

void TelemetryPublisher::publish_stats(const ingest::DecodeStats& stats, bool pass_complete,
                                       std::uint32_t restarts) {
  aosat_topics_DecodeStats out{};
  to_dds(stats, out);
  out.pass_id = impl_->pass_id;
  out.replay = impl_->replay;
  out.pass_complete = pass_complete;
  out.restarts = restarts;
  out.t_utc_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                     std::chrono::system_clock::now().time_since_epoch())
                     .count();
  if (!impl_->write(*impl_->stats_writer, out)) ++timeouts_;
}

// ---- subscriber ------------------------------------------------------------------------------

struct TelemetrySubscriber::Impl {
  const Node& node;
  std::string qos_class;
  WaitSet waitset;
  std::vector<std::function<std::size_t(const Handlers&)>> pollers;
  std::vector<std::function<std::uint64_t()>> lost;
  std::vector<std::shared_ptr<void>> keep;
  std::int64_t source_utc_ns = 0;  // of the sample being handled (source_timestamp())

  template <class T>
  Reader<T>& reader(const std::string& topic_name) {
    auto topic = std::make_shared<Topic<T>>(node.topic<T>(topic_name));
    auto r = std::make_shared<Reader<T>>(qos_class.empty() ? node.reader(*topic)
                                                           : node.reader(*topic, qos_class));
    waitset.attach_data(*r, static_cast<dds_attach_t>(keep.size()));
    keep.push_back(topic);
    keep.push_back(r);
    lost.push_back([r] { return r->samples_lost(); });
    return *r;
  }

  // One topic carrying one or more streams (IMU: IMU_A and IMU_B by imu_id).
  template <class T>
  void add(const ingest::TelemetryDictionary& dict, const std::vector<std::string>& streams,
           const std::string& topic_name) {
    std::vector<std::shared_ptr<Binding<T>>> bindings;
    for (const auto& name : streams) {
      const StreamDef* def = dict.find_stream(name);
      bindings.push_back(def ? std::make_shared<Binding<T>>(*def, "telemetry dictionary")
                             : nullptr);
    }
    if (std::all_of(bindings.begin(), bindings.end(), [](const auto& b) { return !b; })) return;
    Reader<T>& r = reader<T>(topic_name);
    pollers.push_back([this, &r, bindings](const Handlers& h) {
      return r.take_each(
          [&](const T& in, const dds_sample_info_t& info) {
            source_utc_ns = info.source_timestamp;
            std::size_t which = 0;
            if constexpr (std::is_same_v<T, aosat_topics_ImuSample>) which = in.imu_id;
            if (which >= bindings.size() || !bindings[which] || !h.sample) return;
            if (h.accept && !h.accept(in.meta.pass_id, in.meta.replay)) return;
            Sample s;
            read_meta(in.meta, s);
            bindings[which]->from_dds(in, s);
            h.sample(*bindings[which]->def, s, in.meta.pass_id);
          },
          4096);
    });
  }
};

TelemetrySubscriber::TelemetrySubscriber(const Node& node,
                                         const ingest::TelemetryDictionary& dictionary,
                                         const std::string& qos_class)
    : impl_(
          std::make_unique<Impl>(Impl{node, qos_class, WaitSet(node.participant()), {}, {}, {}})) {
  Impl& m = *impl_;
  m.add<aosat_topics_Hk>(dictionary, {"HK"}, topic::kHk);
  m.add<aosat_topics_ImuSample>(dictionary, {"IMU_A", "IMU_B"}, topic::kImu);
  m.add<aosat_topics_Adcs>(dictionary, {"ADCS"}, topic::kAdcs);
  m.add<aosat_topics_PenSample>(dictionary, {"PEN"}, topic::kPen);
  m.add<aosat_topics_Skin>(dictionary, {"SKIN"}, topic::kSkin);
  m.add<aosat_topics_EventVibrator>(dictionary, {"EVENT_VIBRATOR"}, topic::kEventVibrator);
  m.add<aosat_topics_EventGasjet>(dictionary, {"EVENT_GASJET"}, topic::kEventGasjet);
  m.add<aosat_topics_EventBead>(dictionary, {"EVENT_BEAD"}, topic::kEventBead);
  m.add<aosat_topics_EventPenCmd>(dictionary, {"EVENT_PEN_CMD"}, topic::kEventPenCmd);
  m.add<aosat_topics_EventDoor>(dictionary, {"EVENT_DOOR"}, topic::kEventDoor);
  m.add<aosat_topics_EventExperiment>(dictionary, {"EVENT_EXPERIMENT"}, topic::kEventExperiment);
  m.add<aosat_topics_EventSpinCmd>(dictionary, {"EVENT_SPIN_CMD"}, topic::kEventSpinCmd);
  m.add<aosat_topics_EventLight>(dictionary, {"EVENT_LIGHT"}, topic::kEventLight);
  m.add<aosat_topics_TimeCorrPoint>(dictionary, {"TIMECORR"}, topic::kTimeCorrPoint);

  auto& images = m.reader<aosat_topics_Image>(topic::kImage);
  m.pollers.push_back([&m, &images](const Handlers& h) {
    return images.take_each(
        [&](const aosat_topics_Image& in, const dds_sample_info_t& info) {
          m.source_utc_ns = info.source_timestamp;
          if (!h.image) return;
          if (h.accept && !h.accept(in.meta.pass_id, in.meta.replay)) return;
          ingest::DecodedImage img;
          img.camera = in.camera;
          img.image_no = in.image_no;
          img.exposure_us = in.exposure_us;
          img.illumination = in.illumination;
          img.out_of_range = in.out_of_range;
          img.encoding = in.encoding;
          img.width = in.width;
          img.height = in.height;
          img.bytes.assign(in.bytes._buffer, in.bytes._buffer + in.bytes._length);
          img.sclk_ticks = in.meta.sclk_ticks;
          img.t_tai_ns = in.meta.t_tai_ns;
          img.from.t_ert_ns = in.meta.t_ert_ns;
          img.from.vc = in.meta.vc;
          img.from.playback = in.meta.playback;
          img.from.sequence_count = in.meta.sequence_count;
          img.from.packet_hash = in.meta.packet_hash;
          h.image(img, in.meta.pass_id);
        },
        64);
  });
  auto& tc = m.reader<aosat_topics_TimeCorrelation>(topic::kTimeCorrelation);
  const std::int64_t tai_minus_utc = dictionary.time_settings().tai_minus_utc_ns;
  m.pollers.push_back([&tc, tai_minus_utc](const Handlers& h) {
    return tc.take_each([&](const aosat_topics_TimeCorrelation& in, const dds_sample_info_t&) {
      if (!h.time_correlation) return;
      if (h.accept && !h.accept(in.pass_id, in.replay)) return;
      ingest::TimeCorrelation fit;
      fit.tai_minus_utc_ns = tai_minus_utc;
      for (std::uint32_t i = 0; i < in.segments._length; ++i) {
        const auto& s = in.segments._buffer[i];
        fit.segments.push_back({s.sclk0_ticks, s.tai0_ns, s.rate, s.sclk_first_ticks,
                                s.sclk_last_ticks, s.points, s.rms_residual_ns});
      }
      h.time_correlation(fit, in.pass_id);
    });
  });
  auto& stats = m.reader<aosat_topics_DecodeStats>(topic::kDecodeStats);
  m.pollers.push_back([&stats](const Handlers& h) {
    return stats.take_each([&](const aosat_topics_DecodeStats& in, const dds_sample_info_t&) {
      if (h.accept && !h.accept(in.pass_id, in.replay)) return;
      if (h.stats) h.stats(from_dds(in), in);
    });
  });
  auto& rejections = m.reader<aosat_topics_Rejection>(topic::kRejection);
  m.pollers.push_back([&rejections](const Handlers& h) {
    return rejections.take_each([&](const aosat_topics_Rejection& in, const dds_sample_info_t&) {
      if (!h.rejection || in.cause >= ingest::kRejectCauseCount) return;
      if (h.accept && !h.accept(in.pass_id, in.replay)) return;
      h.rejection(static_cast<ingest::RejectCause>(in.cause), in.context ? in.context : "",
                  in.t_ert_ns, in.index, in.pass_id);
    });
  });
}

TelemetrySubscriber::~TelemetrySubscriber() {
  impl_->pollers.clear();
  impl_->lost.clear();
  // Readers (odd slots) before their topics.
  for (std::size_t i = 1; i < impl_->keep.size(); i += 2) impl_->keep[i].reset();
  impl_->keep.clear();
}

std::size_t TelemetrySubscriber::poll(const Handlers& handlers, std::chrono::milliseconds timeout) {
  impl_->waitset.wait(timeout);
  std::size_t n = 0;
  for (auto& p : impl_->pollers) n += p(handlers);
  return n;
}

std::int64_t TelemetrySubscriber::source_timestamp_ns() const {
  return impl_->source_utc_ns;
}

std::uint64_t TelemetrySubscriber::samples_lost() const {
  std::uint64_t n = 0;
  for (const auto& f : impl_->lost) n += f();
  return n;
}

}  // namespace aosat::dds
