#include "aosat/products/pass_product.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <hdf5_hl.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <numeric>
#include <optional>
#include <variant>

#include "aosat/products/time_format.hpp"
#include "experiment_table.hpp"
#include "h5util.hpp"
#include "loss_counters.hpp"

namespace aosat::products {

using h5::Handle;

namespace {

constexpr std::uint16_t kTimecorrApid = 0x070;  // ICD section 4
constexpr std::size_t kCauseBytes = 24;
constexpr std::size_t kAutoFlushBytes = 16u << 20;  // bound the memory a long pass buffers

// One dataset being appended to, with its pending rows as raw bytes of its memory type.
struct Column {
  std::string name;
  hid_t mem_type = H5I_INVALID_HID;  // predefined native type, or a string type owned below
  std::size_t elem_bytes = 0;
  hsize_t columns = 0;  // 0: rank 1
  Handle owned_type;
  Handle ds;
  std::vector<std::uint8_t> pending;
  std::size_t row_bytes() const { return elem_bytes * (columns == 0 ? 1 : columns); }
  template <typename T>
  void push(T v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    pending.insert(pending.end(), p, p + sizeof(T));
  }
  hsize_t pending_rows() const { return row_bytes() == 0 ? 0 : pending.size() / row_bytes(); }
  void flush() {
    append_rows(ds, mem_type, pending.data(), pending_rows());
    pending.clear();
  }
};

struct ColumnSpec {
  std::string name;
  hid_t mem_type;
  hsize_t columns;
  std::string units;
  std::string long_name;
  double scale_factor = 1.0;
  bool has_scale = false;
  // The dictionary's valid raw range (a value outside is kept and its row flagged).
  std::optional<double> dictionary_min = std::nullopt;
  std::optional<double> dictionary_max = std::nullopt;
};

// The provenance columns every stream and image table carries, in this order; the first is the
// dimension scale of the group.
std::vector<ColumnSpec> provenance_specs() {
  return {
      {"time_tai_ns", H5T_NATIVE_INT64, 0, "ns", "generation time (TAI)"},
      {"sclk_ticks", H5T_NATIVE_UINT64, 0, "2^-16 s", "spacecraft clock (coarse<<16 | fine)"},
      {"t_ert_ns", H5T_NATIVE_INT64, 0, "ns", "Earth reception time (TAI)"},
      {"vc", H5T_NATIVE_UINT8, 0, "1", "virtual channel"},
      {"playback", H5T_NATIVE_UINT8, 0, "1", "1: played back from the on-board store (VC 1, 2)"},
      {"sequence_count", H5T_NATIVE_UINT16, 0, "1", "packet sequence count (mod 16384)"},
  };
}

std::vector<ColumnSpec> image_specs(const std::vector<ingest::FieldDef>& header_fields) {
  auto specs = provenance_specs();
  specs.push_back({"image_no", H5T_NATIVE_UINT32, 0, "1", "image number"});
  specs.push_back({"exposure_us", H5T_NATIVE_UINT32, 0, "us", "exposure time"});
  specs.push_back(
      {"illumination", H5T_NATIVE_UINT8, 0, "1", "bit0 LED, bit1 laser 1, bit2 laser 2"});
  specs.push_back({"encoding", H5T_NATIVE_UINT8, 0, "1", "0 raw mono8, 1 PNG, 2 JPEG"});
  specs.push_back({"width", H5T_NATIVE_UINT16, 0, "px", "image width"});
  specs.push_back({"height", H5T_NATIVE_UINT16, 0, "px", "image height"});
  specs.push_back({"byte_count", H5T_NATIVE_UINT64, 0, "byte", "bytes as downlinked"});
  specs.push_back({"out_of_range", H5T_NATIVE_UINT8, 0, "1",
                   "1: a header field that does not frame the image (illumination) lies outside "
                   "its dictionary range (kept)"});
  for (auto& spec : specs)
    for (const auto& f : header_fields)
      if (f.name == spec.name) {
        spec.dictionary_min = f.min;
        spec.dictionary_max = f.max;
      }
  return specs;
}

void describe_column(hid_t ds, const ColumnSpec& spec) {
  h5::write_attr_string(ds, "units", spec.units);
  h5::write_attr_string(ds, "long_name", spec.long_name);
  if (spec.name == "time_tai_ns" || spec.name == "t_ert_ns")
    h5::write_attr_string(ds, "epoch", kTaiEpoch);
  if (spec.has_scale) h5::write_attr_f64(ds, "scale_factor", spec.scale_factor);
  // Not CF valid_min/valid_max: CF readers would mask the flagged values as missing, and they
  // are data (issue 20: kept and flagged, never dropped).
  if (spec.dictionary_min) h5::write_attr_f64(ds, "dictionary_min", *spec.dictionary_min);
  if (spec.dictionary_max) h5::write_attr_f64(ds, "dictionary_max", *spec.dictionary_max);
}

Column make_column(hid_t group, const ColumnSpec& spec, bool compress = true) {
  Column c;
  c.name = spec.name;
  c.mem_type = spec.mem_type;
  c.elem_bytes = H5Tget_size(spec.mem_type);
  c.columns = spec.columns;
  c.ds = h5::create_extendible(group, spec.name, spec.mem_type, spec.columns, compress);
  describe_column(c.ds, spec);
  return c;
}

// Makes the first column the dimension scale of dimension 0 of every other column (H5DS, so
// netCDF/xarray readers see a shared time dimension).
void attach_time_scale(std::vector<Column>& cols) {
  h5::check_status(H5DSset_scale(cols[0].ds, cols[0].name.c_str()), "cannot set dimension scale");
  for (std::size_t i = 1; i < cols.size(); ++i)
    h5::check_status(H5DSattach_scale(cols[i].ds, cols[0].ds, 0), "cannot attach dimension scale");
}

std::string group_of(const ingest::StreamDef& s) {
  // Tagged APIDs (EVENT types) are events; everything else is sampled telemetry.
  return std::string(s.tag ? "/events/" : "/telemetry/") + s.name;
}

template <typename T>
void push_value(Column& c, const ingest::FieldValue& v) {
  std::visit([&](auto x) { c.push(static_cast<T>(x)); }, v);
}

void push_field_value(Column& c, ingest::ScalarType type, const ingest::FieldValue& v) {
  using ingest::ScalarType;
  switch (type) {
    case ScalarType::kU8:
      return push_value<std::uint8_t>(c, v);
    case ScalarType::kU16:
      return push_value<std::uint16_t>(c, v);
    case ScalarType::kU32:
      return push_value<std::uint32_t>(c, v);
    case ScalarType::kU64:
      return push_value<std::uint64_t>(c, v);
    case ScalarType::kI8:
      return push_value<std::int8_t>(c, v);
    case ScalarType::kI16:
      return push_value<std::int16_t>(c, v);
    case ScalarType::kI32:
      return push_value<std::int32_t>(c, v);
    case ScalarType::kI64:
      return push_value<std::int64_t>(c, v);
    case ScalarType::kF32:
      return push_value<float>(c, v);
    case ScalarType::kF64:
      return push_value<double>(c, v);
  }
}

struct StreamState {
  ingest::StreamDef def;
  std::string group_path;
  Handle group;
  std::vector<Column> cols;  // provenance columns, then one per dictionary field
  std::uint64_t written_rows = 0;
  std::uint64_t pending_rows = 0;
};

struct CameraState {
  std::string group_path;
  Handle group;
  std::vector<Column> cols;  // image_specs(...)
  Column bytes;              // staging only: every image's bytes, concatenated
  Column byte_offset;        // staging only: where each image starts in `bytes`
  std::uint64_t bytes_written = 0;
  std::uint64_t written_rows = 0;
  std::uint64_t pending_rows = 0;
};

std::vector<ColumnSpec> stream_specs(const ingest::StreamDef& def) {
  auto specs = provenance_specs();
  for (const auto& f : def.fields) {
    ColumnSpec s{f.name, h5::native_type(f.type), f.count > 1 ? hsize_t{f.count} : hsize_t{0},
                 f.unit, f.description,           f.scale,
                 true};
    s.dictionary_min = f.min;
    s.dictionary_max = f.max;
    specs.push_back(std::move(s));
  }
  specs.push_back({"out_of_range", H5T_NATIVE_UINT8, 0, "1",
                   "1: a value of the row lies outside its field's dictionary_min/max (kept)"});
  // ingest::Sample::sclk_residual_ns: time_tai_ns is taken at sclk_ticks plus this
  specs.push_back({"sclk_residual_ns", H5T_NATIVE_INT32, 0, "ns",
                   "exact SCLK time of the sample (packet SCLK + i x period, ICD 4) minus "
                   "sclk_ticks; 0 for one-sample packets"});
  return specs;
}

Handle ensure_group(hid_t file, const std::string& path) {
  if (h5::link_exists(file, path))
    return h5::group_handle(H5Gopen2(file, path.c_str(), H5P_DEFAULT), "cannot open " + path);
  Handle lcpl = h5::plist_handle(H5Pcreate(H5P_LINK_CREATE), "lcpl");
  H5Pset_create_intermediate_group(lcpl, 1);
  return h5::group_handle(H5Gcreate2(file, path.c_str(), lcpl, H5P_DEFAULT, H5P_DEFAULT),
                          "cannot create group " + path);
}

std::vector<std::string> link_counter_names() {
  std::vector<std::string> names;
  for (const auto& [n, _] : losses::link_fields()) names.push_back(n);
  for (int vc = 0; vc < 8; ++vc) names.push_back(losses::frames_vc_name(vc));
  return names;
}

std::vector<std::uint64_t> link_counter_values(const ingest::DecodeStats& s) {
  std::vector<std::uint64_t> v;
  for (const auto& [_, member] : losses::link_fields()) v.push_back(s.*member);
  for (int vc = 0; vc < 8; ++vc) v.push_back(s.frames_per_vc[vc]);
  return v;
}

std::vector<char> pack_strings(const std::vector<std::string>& items, std::size_t width) {
  std::vector<char> buf(items.size() * width, '\0');
  for (std::size_t i = 0; i < items.size(); ++i)
    std::memcpy(&buf[i * width], items[i].data(), std::min(width, items[i].size()));
  return buf;
}

struct Rejection {
  std::string cause;
  std::string context;
  std::int64_t t_ert_ns;
};

}  // namespace

struct PassProduct::Impl {
  std::filesystem::path path;
  PassInfo info;
  std::vector<ingest::FieldDef> image_header_fields;
  Handle file;
  std::vector<StreamState> streams;
  std::map<std::string, std::size_t> stream_index;
  std::vector<CameraState> cameras;
  // Losses: fixed-size tables overwritten at each flush, and the bounded rejection log.
  Handle cause_count_ds, link_value_ds;
  std::vector<Column> rejection_cols;
  std::vector<Rejection> rejections;  // bounded copy, for the final file
  std::uint64_t rejections_written = 0;
  ingest::DecodeStats stats;
  // Time correlation segments: overwritten at each flush.
  std::vector<Column> segment_cols;
  ingest::TimeCorrelation fit;
  bool fit_dirty = false;
  std::uint64_t segments_written = 0;
  std::size_t pending_bytes = 0;
  WrittenCounts counts;
  bool finished = false;

  void create_layout(hid_t f, bool staging);
  void write_losses(hid_t f, bool staging);
  void write_segments();
  void flush_all();
  void write_final(const std::filesystem::path& tmp);
};

namespace {

void write_root_attrs(hid_t f, const PassInfo& info) {
  h5::write_attr_string(f, "format", "AOSAT+ pass product");
  h5::write_attr_i64(f, "format_version", kFormatVersion);
  h5::write_attr_string(f, "pass_id", info.pass_id);
  h5::write_attr_string(f, "station", info.station);
  h5::write_attr_string(f, "software_version", info.software_version);
  h5::write_attr_string(f, "dictionary", info.dictionary);
  h5::write_attr_string(f, "tai_epoch", kTaiEpoch);
  h5::write_attr_i64(f, "tai_minus_utc_s", info.tai_minus_utc_s);
  h5::write_attr_string(f, "layout", "docs/products.md");
}

std::vector<Column> make_segment_columns(hid_t g) {
  std::vector<ColumnSpec> specs = {
      {"sclk0_ticks", H5T_NATIVE_UINT64, 0, "2^-16 s", "reference SCLK of the segment"},
      {"tai0_ns", H5T_NATIVE_INT64, 0, "ns", "fitted TAI at sclk0"},
      {"rate", H5T_NATIVE_DOUBLE, 0, "s/s", "TAI seconds per SCLK second (1 + drift)"},
      {"sclk_first_ticks", H5T_NATIVE_UINT64, 0, "2^-16 s", "first SCLK covered by points"},
      {"sclk_last_ticks", H5T_NATIVE_UINT64, 0, "2^-16 s", "last SCLK covered by points"},
      {"points", H5T_NATIVE_UINT32, 0, "1", "TIMECORR points in the fit"},
      {"rms_residual_ns", H5T_NATIVE_DOUBLE, 0, "ns", "RMS residual of the fit"},
  };
  std::vector<Column> cols;
  for (const auto& s : specs) cols.push_back(make_column(g, s, false));
  h5::write_attr_string(cols[1].ds, "epoch", kTaiEpoch);
  return cols;
}

}  // namespace

void PassProduct::Impl::create_layout(hid_t f, bool staging) {
  Handle telemetry = ensure_group(f, "/telemetry");
  Handle events = ensure_group(f, "/events");
  for (auto& s : streams) {
    s.group = ensure_group(f, s.group_path);
    h5::write_attr_i64(s.group, "apid", s.def.apid);
    if (s.def.tag) h5::write_attr_i64(s.group, "tag", *s.def.tag);
    s.cols.clear();
    for (const auto& spec : stream_specs(s.def)) s.cols.push_back(make_column(s.group, spec));
    attach_time_scale(s.cols);
  }
  for (int cam = 0; cam < kCameraCount; ++cam) {
    auto& c = cameras[cam];
    c.group = ensure_group(f, c.group_path);
    h5::write_attr_i64(c.group, "camera", cam);
    h5::write_attr_i64(c.group, "apid", 0x060);
    c.cols.clear();
    for (const auto& spec : image_specs(image_header_fields))
      c.cols.push_back(make_column(c.group, spec));
    attach_time_scale(c.cols);
    if (staging) {
      // Bytes of all images of the camera, concatenated, while the pass runs: SWMR cannot create
      // datasets after it starts, so one dataset per image is made at finish().
      c.bytes = make_column(c.group,
                            {"staging_bytes", H5T_NATIVE_UINT8, 0, "byte",
                             "image bytes, concatenated (staging layout)"},
                            false);
      c.byte_offset = make_column(c.group, {"staging_byte_offset", H5T_NATIVE_UINT64, 0, "byte",
                                            "offset of each image in staging_bytes"});
      h5::check_status(H5DSattach_scale(c.byte_offset.ds, c.cols[0].ds, 0), "attach scale");
    }
  }
  Handle losses = ensure_group(f, "/losses");
  Handle rej = ensure_group(f, "/losses/rejections");
  h5::write_attr_i64(rej, "max_rows", static_cast<std::int64_t>(kMaxRejectionLog));
  rejection_cols.clear();
  {
    ColumnSpec cause{"cause", H5I_INVALID_HID, 0, "1", "rejection cause"};
    ColumnSpec ctx{"context", H5I_INVALID_HID, 0, "1", "what was rejected, where"};
    Column c1, c2;
    c1.owned_type = h5::string_type(kCauseBytes);
    c2.owned_type = h5::string_type(kRejectionContextBytes);
    for (auto* pair : {&c1, &c2}) pair->columns = 0;
    c1.name = "cause";
    c1.mem_type = c1.owned_type;
    c1.elem_bytes = kCauseBytes;
    c1.ds = h5::create_extendible(rej, "cause", c1.mem_type, 0);
    describe_column(c1.ds, cause);
    c2.name = "context";
    c2.mem_type = c2.owned_type;
    c2.elem_bytes = kRejectionContextBytes;
    c2.ds = h5::create_extendible(rej, "context", c2.mem_type, 0);
    describe_column(c2.ds, ctx);
    rejection_cols.push_back(std::move(c1));
    rejection_cols.push_back(std::move(c2));
    rejection_cols.push_back(
        make_column(rej, {"t_ert_ns", H5T_NATIVE_INT64, 0, "ns", "Earth reception time (TAI)"}));
    h5::write_attr_string(rejection_cols.back().ds, "epoch", kTaiEpoch);
  }
  write_losses(f, staging);
  Handle tc = ensure_group(f, "/time_correlation");
  Handle seg = ensure_group(f, "/time_correlation/segments");
  segment_cols = make_segment_columns(seg);
  // The raw TIMECORR points are the TIMECORR stream itself; link to it rather than copy.
  for (const auto& s : streams)
    if (s.def.apid == kTimecorrApid && !s.def.tag)
      H5Lcreate_soft(s.group_path.c_str(), tc, "points", H5P_DEFAULT, H5P_DEFAULT);
}

// /losses/cause + /losses/count (one row per cause), /losses/link/name + value.
void PassProduct::Impl::write_losses(hid_t f, bool staging) {
  std::vector<std::string> causes;
  std::vector<std::uint64_t> counts_v;
  for (std::size_t i = 0; i < ingest::kRejectCauseCount; ++i) {
    causes.emplace_back(ingest::reject_cause_name(static_cast<ingest::RejectCause>(i)));
    counts_v.push_back(stats.rejected[i]);
  }
  const auto names = link_counter_names();
  const auto values = link_counter_values(stats);
  if (!cause_count_ds.valid() || !staging) {
    Handle losses = ensure_group(f, "/losses");
    Handle st = h5::string_type(kCauseBytes);
    const auto cause_buf = pack_strings(causes, kCauseBytes);
    h5::write_fixed(losses, "cause", st, cause_buf.data(), causes.size());
    h5::write_fixed(losses, "count", H5T_NATIVE_UINT64, counts_v.data(), counts_v.size());
    Handle link = ensure_group(f, "/losses/link");
    const auto name_buf = pack_strings(names, kCauseBytes);
    h5::write_fixed(link, "name", st, name_buf.data(), names.size());
    h5::write_fixed(link, "value", H5T_NATIVE_UINT64, values.data(), values.size());
    Handle cause_ds = h5::dataset_handle(H5Dopen2(losses, "cause", H5P_DEFAULT), "cause");
    Handle name_ds = h5::dataset_handle(H5Dopen2(link, "name", H5P_DEFAULT), "name");
    H5DSset_scale(cause_ds, "cause");
    H5DSset_scale(name_ds, "name");
    cause_count_ds = h5::dataset_handle(H5Dopen2(losses, "count", H5P_DEFAULT), "count");
    link_value_ds = h5::dataset_handle(H5Dopen2(link, "value", H5P_DEFAULT), "value");
    H5DSattach_scale(cause_count_ds, cause_ds, 0);
    H5DSattach_scale(link_value_ds, name_ds, 0);
    h5::write_attr_string(cause_count_ds, "units", "1");
    h5::write_attr_string(cause_count_ds, "long_name", "rejections by cause");
    h5::write_attr_string(link_value_ds, "units", "1");
    h5::write_attr_string(link_value_ds, "long_name", "receive-chain counters (DecodeStats)");
    return;
  }
  h5::check_status(
      H5Dwrite(cause_count_ds, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, counts_v.data()),
      "cannot write /losses/count");
  h5::check_status(
      H5Dwrite(link_value_ds, H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()),
      "cannot write /losses/link/value");
}

void PassProduct::Impl::write_segments() {
  // Rewrites all rows; the table only grows during a pass (a segment is never withdrawn).
  const auto& segs = fit.segments;
  const hsize_t n = segs.size();
  if (n < segments_written) return;
  for (auto& c : segment_cols) c.pending.clear();
  for (const auto& s : segs) {
    segment_cols[0].push(s.sclk0_ticks);
    segment_cols[1].push(s.tai0_ns);
    segment_cols[2].push(s.rate);
    segment_cols[3].push(s.sclk_first_ticks);
    segment_cols[4].push(s.sclk_last_ticks);
    segment_cols[5].push(s.points);
    segment_cols[6].push(s.rms_residual_ns);
  }
  for (auto& c : segment_cols) {
    hsize_t dims[1] = {n};
    h5::check_status(H5Dset_extent(c.ds, dims), "cannot extend time correlation table");
    if (n > 0)
      h5::check_status(H5Dwrite(c.ds, c.mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, c.pending.data()),
                       "cannot write time correlation table");
    c.pending.clear();
  }
  segments_written = n;
}

PassProduct::PassProduct(const std::filesystem::path& path, const PassInfo& info,
                         const std::vector<ingest::StreamDef>& streams,
                         const std::vector<ingest::FieldDef>& image_header_fields)
    : impl_(std::make_unique<Impl>()) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // our exceptions carry the message
  auto& m = *impl_;
  m.path = path;
  m.info = info;
  m.image_header_fields = image_header_fields;
  for (const auto& s : streams) {
    if (m.stream_index.count(s.name))
      throw ProductError("cannot create product '" + path.string() + "': stream '" + s.name +
                         "' declared twice");
    m.stream_index[s.name] = m.streams.size();
    StreamState st;
    st.def = s;
    st.group_path = group_of(s);
    m.streams.push_back(std::move(st));
    m.counts.samples_by_stream[s.name] = 0;
  }
  m.cameras.resize(kCameraCount);
  for (int cam = 0; cam < kCameraCount; ++cam)
    m.cameras[cam].group_path = "/images/cam" + std::to_string(cam);

  const std::string where = "cannot create product '" + path.string() + "'";
  try {
    // SWMR needs the latest file format (HDF5 1.10: superblock v3).
    Handle fapl = h5::plist_handle(H5Pcreate(H5P_FILE_ACCESS), where);
    H5Pset_libver_bounds(fapl, H5F_LIBVER_LATEST, H5F_LIBVER_LATEST);
    m.file = h5::file_handle(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl), where);
    write_root_attrs(m.file, info);
    h5::write_attr_u8(m.file, "complete", 0);
    m.create_layout(m.file, true);
    h5::check_status(H5Fflush(m.file, H5F_SCOPE_GLOBAL), where);
    h5::check_status(H5Fstart_swmr_write(m.file), where + ": cannot start SWMR write mode");
  } catch (const ProductError& e) {
    const std::string msg = e.what();
    throw ProductError(msg.rfind(where, 0) == 0 ? msg : where + ": " + msg);
  }
}

PassProduct::~PassProduct() {
  if (!impl_ || impl_->finished || !impl_->file.valid()) return;
  try {
    flush();
  } catch (...) {
    // A destructor must not throw; what was flushed before stays readable.
  }
}

const std::filesystem::path& PassProduct::path() const {
  return impl_->path;
}
const WrittenCounts& PassProduct::written() const {
  return impl_->counts;
}

void PassProduct::add_sample(const ingest::StreamDef& stream, const ingest::Sample& sample) {
  auto& m = *impl_;
  if (m.finished) throw ProductError("add_sample after finish on '" + m.path.string() + "'");
  const auto it = m.stream_index.find(stream.name);
  if (it == m.stream_index.end())
    throw ProductError("product '" + m.path.string() + "': stream '" + stream.name +
                       "' is not in the dictionary it was created with");
  auto& s = m.streams[it->second];
  if (sample.values.size() != s.def.value_count())
    throw ProductError("product '" + m.path.string() + "': stream '" + stream.name +
                       "' sample has " + std::to_string(sample.values.size()) +
                       " values, dictionary declares " + std::to_string(s.def.value_count()));
  s.cols[0].push(sample.t_tai_ns);
  s.cols[1].push(sample.sclk_ticks);
  s.cols[2].push(sample.from.t_ert_ns);
  s.cols[3].push(sample.from.vc);
  s.cols[4].push(static_cast<std::uint8_t>(sample.from.playback ? 1 : 0));
  s.cols[5].push(sample.from.sequence_count);
  std::size_t v = 0;
  std::uint8_t out_of_range = 0;
  for (std::size_t f = 0; f < s.def.fields.size(); ++f) {
    const auto& fd = s.def.fields[f];
    for (std::uint32_t k = 0; k < fd.count; ++k) {
      if (fd.min || fd.max) {
        const double x =
            std::visit([](auto r) { return static_cast<double>(r); }, sample.values[v]);
        if ((fd.min && !(x >= *fd.min)) || (fd.max && !(x <= *fd.max))) out_of_range = 1;
      }
      push_field_value(s.cols[6 + f], fd.type, sample.values[v++]);
    }
  }
  s.cols[6 + s.def.fields.size()].push(out_of_range);
  s.cols[7 + s.def.fields.size()].push(sample.sclk_residual_ns);
  ++s.pending_rows;
  m.pending_bytes += 40 + sample.values.size() * 8;
  if (m.pending_bytes > kAutoFlushBytes) m.flush_all();
}

void PassProduct::add_image(const ingest::DecodedImage& image) {
  auto& m = *impl_;
  if (m.finished) throw ProductError("add_image after finish on '" + m.path.string() + "'");
  if (image.camera >= kCameraCount) {
    add_rejection(ingest::RejectCause::kBadField,
                  "image " + std::to_string(image.image_no) + ": camera " +
                      std::to_string(image.camera) + " is not 0..3",
                  image.from.t_ert_ns);
    return;
  }
  auto& c = m.cameras[image.camera];
  c.cols[0].push(image.t_tai_ns);
  c.cols[1].push(image.sclk_ticks);
  c.cols[2].push(image.from.t_ert_ns);
  c.cols[3].push(image.from.vc);
  c.cols[4].push(static_cast<std::uint8_t>(image.from.playback ? 1 : 0));
  c.cols[5].push(image.from.sequence_count);
  c.cols[6].push(image.image_no);
  c.cols[7].push(image.exposure_us);
  c.cols[8].push(image.illumination);
  c.cols[9].push(image.encoding);
  c.cols[10].push(image.width);
  c.cols[11].push(image.height);
  c.cols[12].push(static_cast<std::uint64_t>(image.bytes.size()));
  c.cols[13].push(static_cast<std::uint8_t>(image.out_of_range ? 1 : 0));
  c.byte_offset.push(c.bytes_written + c.bytes.pending.size());
  c.bytes.pending.insert(c.bytes.pending.end(), image.bytes.begin(), image.bytes.end());
  ++c.pending_rows;
  m.pending_bytes += image.bytes.size() + 64;
  if (m.pending_bytes > kAutoFlushBytes) m.flush_all();
}

void PassProduct::add_rejection(ingest::RejectCause cause, const std::string& context,
                                std::int64_t t_ert_ns) {
  auto& m = *impl_;
  if (m.rejections.size() >= kMaxRejectionLog) return;  // counted in /losses regardless
  Rejection r{std::string(ingest::reject_cause_name(cause)),
              context.substr(0, kRejectionContextBytes), t_ert_ns};
  std::vector<char> cause_buf(kCauseBytes, '\0'), ctx_buf(kRejectionContextBytes, '\0');
  std::memcpy(cause_buf.data(), r.cause.data(), std::min(kCauseBytes, r.cause.size()));
  std::memcpy(ctx_buf.data(), r.context.data(), r.context.size());
  m.rejection_cols[0].pending.insert(m.rejection_cols[0].pending.end(), cause_buf.begin(),
                                     cause_buf.end());
  m.rejection_cols[1].pending.insert(m.rejection_cols[1].pending.end(), ctx_buf.begin(),
                                     ctx_buf.end());
  m.rejection_cols[2].push(t_ert_ns);
  m.rejections.push_back(std::move(r));
}

void PassProduct::set_time_correlation(const ingest::TimeCorrelation& fit) {
  impl_->fit = fit;
  impl_->fit_dirty = true;
}

void PassProduct::set_stats(const ingest::DecodeStats& stats) {
  impl_->stats = stats;
}

void PassProduct::Impl::flush_all() {
  for (auto& s : streams) {
    if (s.pending_rows == 0) continue;
    for (auto& c : s.cols) c.flush();
    s.written_rows += s.pending_rows;
    counts.samples += s.pending_rows;
    counts.samples_by_stream[s.def.name] = s.written_rows;
    s.pending_rows = 0;
  }
  for (auto& c : cameras) {
    if (c.pending_rows == 0) continue;
    c.bytes_written += c.bytes.pending.size();
    c.bytes.flush();
    c.byte_offset.flush();
    for (auto& col : c.cols) col.flush();
    c.written_rows += c.pending_rows;
    counts.images += c.pending_rows;
    c.pending_rows = 0;
  }
  const auto new_rejections = rejection_cols[2].pending_rows();
  for (auto& c : rejection_cols) c.flush();
  rejections_written += new_rejections;
  write_losses(file, true);
  if (fit_dirty) write_segments();
  fit_dirty = false;
  pending_bytes = 0;
}

WrittenCounts PassProduct::flush() {
  auto& m = *impl_;
  if (m.finished) return m.counts;
  const WrittenCounts before = m.counts;
  try {
    m.flush_all();
    h5::check_status(H5Fflush(m.file, H5F_SCOPE_GLOBAL), "H5Fflush failed");
  } catch (const ProductError& e) {
    m.counts = before;
    throw ProductError("cannot write product '" + m.path.string() + "': " + e.what());
  }
  m.counts.rejections_logged = m.rejections_written;
  return m.counts;
}

namespace {

// Generation time of every staged row from the final time correlation: samples decoded before
// the first TIMECORR point (or while the fit was still converging) get the TAI of the fit that
// covers the whole pass. Without any fit, the time in force at decoding is kept.
std::vector<std::int64_t> final_tai(hid_t group, const ingest::TimeCorrelation& fit) {
  Handle t_ds = h5::dataset_handle(H5Dopen2(group, "time_tai_ns", H5P_DEFAULT), "time_tai_ns");
  auto tai = h5::read_column<std::int64_t>(t_ds, H5T_NATIVE_INT64);
  if (!fit.valid()) return tai;
  Handle s_ds = h5::dataset_handle(H5Dopen2(group, "sclk_ticks", H5P_DEFAULT), "sclk_ticks");
  const auto sclk = h5::read_column<std::uint64_t>(s_ds, H5T_NATIVE_UINT64);
  std::vector<std::int32_t> residual;  // stream tables only (images are one-sample packets)
  if (h5::link_exists(group, "sclk_residual_ns")) {
    Handle r_ds =
        h5::dataset_handle(H5Dopen2(group, "sclk_residual_ns", H5P_DEFAULT), "sclk_residual_ns");
    residual = h5::read_column<std::int32_t>(r_ds, H5T_NATIVE_INT32);
  }
  for (std::size_t i = 0; i < tai.size() && i < sclk.size(); ++i)
    tai[i] = fit.to_tai_ns(sclk[i], i < residual.size() ? residual[i] : 0);
  return tai;
}

// Row order that sorts by TAI (stable: equal times keep arrival order).
std::vector<std::size_t> tai_order(const std::vector<std::int64_t>& t) {
  std::vector<std::size_t> order(t.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return t[a] < t[b]; });
  return order;
}

std::vector<std::uint8_t> permute_rows(const std::vector<std::uint8_t>& in, std::size_t row_bytes,
                                       const std::vector<std::size_t>& order) {
  std::vector<std::uint8_t> out(in.size());
  for (std::size_t i = 0; i < order.size(); ++i)
    std::memcpy(&out[i * row_bytes], &in[order[i] * row_bytes], row_bytes);
  return out;
}

void copy_sorted(hid_t src_group, std::vector<Column>& dst_cols,
                 const std::vector<std::size_t>& order, const std::vector<std::int64_t>& tai) {
  for (auto& c : dst_cols) {
    if (c.name == "time_tai_ns") {
      std::vector<std::int64_t> sorted(order.size());
      for (std::size_t i = 0; i < order.size(); ++i) sorted[i] = tai[order[i]];
      h5::append_rows(c.ds, c.mem_type, sorted.data(), order.size());
      continue;
    }
    Handle src = h5::dataset_handle(H5Dopen2(src_group, c.name.c_str(), H5P_DEFAULT),
                                    "cannot reopen staging dataset '" + c.name + "'");
    Handle mtype;
    const auto raw = h5::read_all(src, mtype);
    const auto sorted = permute_rows(raw, c.row_bytes(), order);
    h5::append_rows(c.ds, c.mem_type, sorted.data(), order.size());
  }
}

}  // namespace

void PassProduct::Impl::write_final(const std::filesystem::path& tmp) {
  Handle src = h5::file_handle(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT),
                               "cannot reopen staging product");
  Handle dst = h5::file_handle(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT),
                               "cannot create '" + tmp.string() + "'");
  write_root_attrs(dst, info);
  cause_count_ds.reset();
  link_value_ds.reset();
  create_layout(dst, false);

  std::int64_t t_min = 0, t_max = 0;
  bool any = false;
  auto cover = [&](hid_t time_ds) {
    const auto t = h5::read_column<std::int64_t>(time_ds, H5T_NATIVE_INT64);
    for (auto v : t) {
      if (!any || v < t_min) t_min = v;
      if (!any || v > t_max) t_max = v;
      any = true;
    }
  };
  for (auto& s : streams) {
    Handle g = h5::group_handle(H5Gopen2(src, s.group_path.c_str(), H5P_DEFAULT),
                                "cannot reopen " + s.group_path);
    const auto tai_final = final_tai(g, fit);
    const auto order = tai_order(tai_final);
    copy_sorted(g, s.cols, order, tai_final);
    cover(s.cols[0].ds);
  }
  for (int cam = 0; cam < kCameraCount; ++cam) {
    auto& c = cameras[cam];
    Handle g = h5::group_handle(H5Gopen2(src, c.group_path.c_str(), H5P_DEFAULT),
                                "cannot reopen " + c.group_path);
    const auto tai = final_tai(g, fit);
    const auto order = tai_order(tai);
    copy_sorted(g, c.cols, order, tai);
    cover(c.cols[0].ds);
    Handle off_ds = h5::dataset_handle(H5Dopen2(g, "staging_byte_offset", H5P_DEFAULT), "offsets");
    Handle bytes_ds = h5::dataset_handle(H5Dopen2(g, "staging_bytes", H5P_DEFAULT), "bytes");
    const auto offsets = h5::read_column<std::uint64_t>(off_ds, H5T_NATIVE_UINT64);
    Handle mtype;
    const auto all_bytes = h5::read_all(bytes_ds, mtype);
    auto read_meta = [&](const char* name) {
      Handle d = h5::dataset_handle(H5Dopen2(g, name, H5P_DEFAULT), name);
      return h5::read_column<std::uint64_t>(d, H5T_NATIVE_UINT64);  // converted by HDF5
    };
    auto read_i64 = [&](const char* name) {
      Handle d = h5::dataset_handle(H5Dopen2(g, name, H5P_DEFAULT), name);
      return h5::read_column<std::int64_t>(d, H5T_NATIVE_INT64);
    };
    const auto counts_b = read_meta("byte_count");
    const auto image_no = read_meta("image_no");
    const auto exposure = read_meta("exposure_us");
    const auto illum = read_meta("illumination");
    const auto enc = read_meta("encoding");
    const auto width = read_meta("width");
    const auto height = read_meta("height");
    const auto sclk = read_meta("sclk_ticks");
    const auto vc = read_meta("vc");
    const auto ert = read_i64("t_ert_ns");
    std::map<std::string, int> used;
    for (std::size_t row = 0; row < order.size(); ++row) {
      const std::size_t i = order[row];
      if (offsets[i] + counts_b[i] > all_bytes.size())
        throw ProductError("staging image bytes of " + c.group_path + " are truncated");
      char name[48];
      std::snprintf(name, sizeof name, "image_%06llu",
                    static_cast<unsigned long long>(image_no[i]));
      std::string ds_name = name;
      if (used[ds_name]++ > 0) ds_name += "_" + std::to_string(used[ds_name] - 1);
      const std::uint8_t* data = all_bytes.data() + offsets[i];
      const bool raw_mono8 = enc[i] == 0 && counts_b[i] == width[i] * height[i] && counts_b[i] > 0;
      if (raw_mono8) {
        // The HDF5 Image spec (H5IM): CLASS=IMAGE, so HDFView and h5py users see a picture.
        h5::check_status(H5IMmake_image_8bit(c.group, ds_name.c_str(), width[i], height[i], data),
                         "cannot write " + c.group_path + "/" + ds_name);
      } else {
        h5::write_fixed(c.group, ds_name, H5T_NATIVE_UINT8, data, counts_b[i]);
      }
      Handle d = h5::dataset_handle(H5Dopen2(c.group, ds_name.c_str(), H5P_DEFAULT), ds_name);
      h5::write_attr_i64(d, "camera", cam);
      h5::write_attr_i64(d, "image_no", static_cast<std::int64_t>(image_no[i]));
      h5::write_attr_i64(d, "exposure_us", static_cast<std::int64_t>(exposure[i]));
      h5::write_attr_i64(d, "illumination", static_cast<std::int64_t>(illum[i]));
      h5::write_attr_i64(d, "encoding", static_cast<std::int64_t>(enc[i]));
      h5::write_attr_string(d, "encoding_name",
                            enc[i] == 0   ? "mono8"
                            : enc[i] == 1 ? "png"
                            : enc[i] == 2 ? "jpeg"
                                          : "unknown");
      h5::write_attr_i64(d, "width", static_cast<std::int64_t>(width[i]));
      h5::write_attr_i64(d, "height", static_cast<std::int64_t>(height[i]));
      h5::write_attr_u64(d, "sclk_ticks", sclk[i]);
      h5::write_attr_i64(d, "time_tai_ns", tai[i]);
      h5::write_attr_i64(d, "t_ert_ns", ert[i]);
      h5::write_attr_i64(d, "vc", static_cast<std::int64_t>(vc[i]));
      h5::write_attr_i64(d, "row", static_cast<std::int64_t>(row));
    }
  }
  // Rejection log and losses from memory (identical to what was flushed).
  for (const auto& r : rejections) {
    std::vector<char> cause_buf(kCauseBytes, '\0'), ctx_buf(kRejectionContextBytes, '\0');
    std::memcpy(cause_buf.data(), r.cause.data(), std::min(kCauseBytes, r.cause.size()));
    std::memcpy(ctx_buf.data(), r.context.data(), r.context.size());
    rejection_cols[0].pending.insert(rejection_cols[0].pending.end(), cause_buf.begin(),
                                     cause_buf.end());
    rejection_cols[1].pending.insert(rejection_cols[1].pending.end(), ctx_buf.begin(),
                                     ctx_buf.end());
    rejection_cols[2].push(r.t_ert_ns);
  }
  for (auto& c : rejection_cols) c.flush();
  segments_written = 0;
  write_segments();
  // The experiments, from the final rows just written (sorted, TAI from the final fit): both
  // writers of a pass (aosat ingest, aosat-archiverd) finish through here.
  experiment_table::write(dst, derive_experiments(experiment_table::read_inputs(
                                   dst, any ? t_min : 0, any ? t_max : 0)));
  h5::write_attr_i64(dst, "start_tai_ns", any ? t_min : 0);
  h5::write_attr_i64(dst, "stop_tai_ns", any ? t_max : 0);
  h5::write_attr_string(dst, "start_utc",
                        any ? tai_ns_to_utc_iso(t_min, info.tai_minus_utc_s) : "");
  h5::write_attr_string(dst, "stop_utc", any ? tai_ns_to_utc_iso(t_max, info.tai_minus_utc_s) : "");
  h5::write_attr_u8(dst, "complete", 1);
  // Close every handle into dst before the file itself.
  for (auto& s : streams) {
    s.cols.clear();
    s.group.reset();
  }
  for (auto& c : cameras) {
    c.cols.clear();
    c.group.reset();
  }
  rejection_cols.clear();
  segment_cols.clear();
  cause_count_ds.reset();
  link_value_ds.reset();
  h5::check_status(H5Fflush(dst, H5F_SCOPE_GLOBAL), "cannot flush final product");
}

void PassProduct::finish() {
  auto& m = *impl_;
  if (m.finished) return;
  flush();
  // Close the staging file (every handle into it) so it can be reopened normally.
  for (auto& s : m.streams) {
    s.cols.clear();
    s.group.reset();
  }
  for (auto& c : m.cameras) {
    c.cols.clear();
    c.bytes = Column{};
    c.byte_offset = Column{};
    c.group.reset();
  }
  m.rejection_cols.clear();
  m.segment_cols.clear();
  m.cause_count_ds.reset();
  m.link_value_ds.reset();
  m.file.reset();
  m.finished = true;
  const std::filesystem::path tmp = m.path.string() + ".tmp";
  try {
    m.write_final(tmp);
    // Durable before it replaces the staging file: a crash now leaves one or the other.
    const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd >= 0) {
      ::fsync(fd);
      ::close(fd);
    }
    std::filesystem::rename(tmp, m.path);
  } catch (const std::exception& e) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw ProductError("cannot finish product '" + m.path.string() + "': " + e.what());
  }
}

}  // namespace aosat::products
