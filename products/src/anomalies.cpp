// /anomalies of the pass product (anomalies.hpp, docs/products.md "Anomalies"): one row per
// anomaly, fixed-length strings and numbers in parallel datasets on the row dimension, like
// /experiments, so h5py reads it without our code.
#include "aosat/products/anomalies.hpp"

#include <hdf5.h>
#include <hdf5_hl.h>

#include <cstring>
#include <functional>

#include "aosat/products/pass_product.hpp"
#include "h5util.hpp"

namespace aosat::products {

using h5::Handle;

namespace {

constexpr const char* kGroup = "/anomalies";
constexpr const char* kSkippedSep = "\n";

struct TextColumn {
  const char* name;
  std::size_t bytes;  // fixed width; longer text is cut (the catalogue keeps it whole)
  std::string Anomaly::*member;
  const char* long_name;
};

const std::vector<TextColumn>& text_columns() {
  static const std::vector<TextColumn> cols = {
      {"id", 64, &Anomaly::id, "anomaly id: <pass_id>-<n>"},
      {"rule", 64, &Anomaly::rule, "rule of the check config that raised it"},
      {"kind", 24, &Anomaly::kind, "limit, rate, stuck, cadence, dictionary_range, ..."},
      {"severity", 16, &Anomaly::severity, "warning or critical"},
      {"stream", 32, &Anomaly::stream, "stream (group under /telemetry or /events)"},
      {"field", 48, &Anomaly::field, "field[element]"},
      {"unit", 16, &Anomaly::unit, "unit of value and limit"},
      {"message", 256, &Anomaly::message, "what happened, for an operator"},
  };
  return cols;
}

Handle open_file(const std::filesystem::path& path, unsigned flags) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // our exceptions carry the message
  if (!std::filesystem::exists(path)) throw ProductError(path.string() + ": no such file");
  const hid_t id = H5Fopen(path.c_str(), flags, H5P_DEFAULT);
  if (id < 0)
    throw ProductError(path.string() +
                       ": not a readable finished pass product (a killed writer leaves it "
                       "flagged: h5clear -s it, or ingest the raw archive again)");
  return Handle(id, H5Fclose);
}

template <typename T>
void write_numbers(hid_t g, const char* name, hid_t type, const std::vector<Anomaly>& a,
                   const std::function<T(const Anomaly&)>& get, const char* units,
                   const char* long_name) {
  std::vector<T> v;
  for (const auto& x : a) v.push_back(get(x));
  h5::write_fixed(g, name, type, v.data(), v.size());
  Handle ds = h5::dataset_handle(H5Dopen2(g, name, H5P_DEFAULT), name);
  h5::write_attr_string(ds, "units", units);
  h5::write_attr_string(ds, "long_name", long_name);
}

}  // namespace

void write_anomalies(const std::filesystem::path& pass_h5, const std::vector<Anomaly>& anomalies,
                     const AnomalyRunInfo& info) {
  const std::string where = "cannot write anomalies into '" + pass_h5.string() + "'";
  try {
    Handle f = open_file(pass_h5, H5F_ACC_RDWR);
    if (h5::link_exists(f, kGroup))
      h5::check_status(H5Ldelete(f, kGroup, H5P_DEFAULT), "cannot replace " + std::string(kGroup));
    Handle g = h5::group_handle(H5Gcreate2(f, kGroup, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                                "cannot create /anomalies");
    for (const auto& c : text_columns()) {
      std::vector<char> buf(anomalies.size() * c.bytes, '\0');
      for (std::size_t i = 0; i < anomalies.size(); ++i) {
        const std::string& s = anomalies[i].*c.member;
        std::memcpy(&buf[i * c.bytes], s.data(), std::min(c.bytes, s.size()));
      }
      Handle st = h5::string_type(c.bytes);
      h5::write_fixed(g, c.name, st, buf.data(), anomalies.size());
      Handle ds = h5::dataset_handle(H5Dopen2(g, c.name, H5P_DEFAULT), c.name);
      h5::write_attr_string(ds, "long_name", c.long_name);
    }
    write_numbers<std::int64_t>(
        g, "start_tai_ns", H5T_NATIVE_INT64, anomalies,
        [](const Anomaly& a) { return a.start_tai_ns; }, "ns", "first violating sample (TAI)");
    write_numbers<std::int64_t>(
        g, "stop_tai_ns", H5T_NATIVE_INT64, anomalies,
        [](const Anomaly& a) { return a.stop_tai_ns; }, "ns", "last violating sample (TAI)");
    write_numbers<std::uint64_t>(
        g, "samples", H5T_NATIVE_UINT64, anomalies, [](const Anomaly& a) { return a.samples; }, "1",
        "violating samples merged into the anomaly");
    write_numbers<double>(
        g, "value", H5T_NATIVE_DOUBLE, anomalies, [](const Anomaly& a) { return a.value; },
        "see unit", "worst value over the range");
    write_numbers<double>(
        g, "limit", H5T_NATIVE_DOUBLE, anomalies, [](const Anomaly& a) { return a.limit; },
        "see unit", "the limit that value broke");
    for (const char* t : {"start_tai_ns", "stop_tai_ns"}) {
      Handle ds = h5::dataset_handle(H5Dopen2(g, t, H5P_DEFAULT), t);
      h5::write_attr_string(ds, "epoch", kTaiEpoch);
    }
    std::string skipped;
    for (const auto& s : info.skipped) skipped += (skipped.empty() ? "" : kSkippedSep) + s;
    h5::write_attr_i64(g, "count", static_cast<std::int64_t>(anomalies.size()));
    h5::write_attr_string(g, "config", info.config);
    h5::write_attr_string(g, "software_version", info.software_version);
    h5::write_attr_string(g, "skipped", skipped);
    h5::check_status(H5Fflush(f, H5F_SCOPE_GLOBAL), "cannot flush");
  } catch (const ProductError& e) {
    const std::string msg = e.what();
    throw ProductError(msg.rfind(where, 0) == 0 ? msg : where + ": " + msg);
  }
}

bool has_anomalies(const std::filesystem::path& pass_h5) {
  Handle f = open_file(pass_h5, H5F_ACC_RDONLY);
  return h5::link_exists(f, kGroup);
}

std::vector<Anomaly> read_anomalies(const std::filesystem::path& pass_h5, AnomalyRunInfo* info) {
  Handle f = open_file(pass_h5, H5F_ACC_RDONLY);
  const std::string where = pass_h5.string() + ":" + kGroup;
  if (!h5::link_exists(f, kGroup))
    throw ProductError(where + ": no such group (run 'aosat check' on the product first)");
  Handle g = h5::group_handle(H5Gopen2(f, kGroup, H5P_DEFAULT), where);
  auto open = [&](const char* name) {
    if (!h5::link_exists(g, name)) throw ProductError(where + ": no dataset " + name);
    return h5::dataset_handle(H5Dopen2(g, name, H5P_DEFAULT), where + "/" + name);
  };
  const std::size_t n = h5::row_count(open("id"));
  std::vector<Anomaly> out(n);
  for (const auto& c : text_columns()) {
    const auto v = h5::read_strings(open(c.name));
    if (v.size() != n) throw ProductError(where + "/" + c.name + ": row count differs from id");
    for (std::size_t i = 0; i < n; ++i) out[i].*c.member = v[i];
  }
  auto numbers = [&](const char* name, hid_t type, auto sample) {
    using T = decltype(sample);
    const auto v = h5::read_column<T>(open(name), type);
    if (v.size() != n) throw ProductError(where + "/" + name + ": row count differs from id");
    return v;
  };
  const auto t0 = numbers("start_tai_ns", H5T_NATIVE_INT64, std::int64_t{});
  const auto t1 = numbers("stop_tai_ns", H5T_NATIVE_INT64, std::int64_t{});
  const auto ns = numbers("samples", H5T_NATIVE_UINT64, std::uint64_t{});
  const auto val = numbers("value", H5T_NATIVE_DOUBLE, double{});
  const auto lim = numbers("limit", H5T_NATIVE_DOUBLE, double{});
  for (std::size_t i = 0; i < n; ++i) {
    out[i].start_tai_ns = t0[i];
    out[i].stop_tai_ns = t1[i];
    out[i].samples = ns[i];
    out[i].value = val[i];
    out[i].limit = lim[i];
  }
  if (info != nullptr) {
    info->config = h5::has_attr(g, "config") ? h5::read_attr_string(g, "config") : "";
    info->software_version =
        h5::has_attr(g, "software_version") ? h5::read_attr_string(g, "software_version") : "";
    info->skipped.clear();
    const std::string s = h5::has_attr(g, "skipped") ? h5::read_attr_string(g, "skipped") : "";
    std::size_t pos = 0;
    while (pos < s.size()) {
      const std::size_t next = s.find(kSkippedSep, pos);
      info->skipped.push_back(s.substr(pos, next == std::string::npos ? next : next - pos));
      if (next == std::string::npos) break;
      pos = next + 1;
    }
  }
  return out;
}

}  // namespace aosat::products
