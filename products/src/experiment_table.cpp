#include "experiment_table.hpp"

#include <charconv>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "aosat/products/pass_tables.hpp"
#include "h5util.hpp"

namespace aosat::products::experiment_table {

using h5::Handle;

namespace {

constexpr std::uint16_t kHkApid = 0x010;  // ICD section 4
constexpr const char* kRoot = "/experiments";
constexpr const char* kCommands = "/experiments/commands";
constexpr std::size_t kNameBytes = 16;

Handle open_group(hid_t loc, const std::string& path) {
  return h5::group_handle(H5Gopen2(loc, path.c_str(), H5P_DEFAULT), "cannot open " + path);
}

Handle open_dataset(hid_t group, const std::string& group_path, const std::string& name) {
  if (H5Lexists(group, name.c_str(), H5P_DEFAULT) <= 0)
    throw ProductError(group_path + " has no dataset '" + name + "'");
  return h5::dataset_handle(H5Dopen2(group, name.c_str(), H5P_DEFAULT),
                            "cannot open " + group_path + "/" + name);
}

template <typename T>
std::vector<T> column(hid_t group, const std::string& group_path, const std::string& name,
                      hid_t mem_type) {
  Handle ds = open_dataset(group, group_path, name);
  return h5::read_column<T>(ds, mem_type);
}

// An f32 field as the shortest decimal that reads back as the same f32 (0.4875, not
// 0.48750001192092896): the JSON text stays readable and converts back exactly.
double shortest_f32(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf - 1, static_cast<float>(v));
  *r.ptr = '\0';
  return std::strtod(buf, nullptr);
}

// The dictionary fields of every row of an event group as JSON objects of raw values.
std::vector<std::string> fields_json(hid_t group, const std::string& group_path, std::size_t rows) {
  std::vector<nlohmann::json> objects(rows, nlohmann::json::object());
  for (const auto& name : h5::child_names(group)) {
    if (is_provenance_column(name)) continue;
    Handle ds = open_dataset(group, group_path, name);
    Handle type =
        h5::type_handle(H5Dget_type(ds), "cannot read type of " + group_path + "/" + name);
    const H5T_class_t cls = H5Tget_class(type);
    const hsize_t width = h5::column_count(ds);
    if (h5::row_count(ds) != rows)
      throw ProductError(group_path + "/" + name + " has " + std::to_string(h5::row_count(ds)) +
                         " rows, time_tai_ns " + std::to_string(rows));
    auto put = [&](const auto& values) {
      for (std::size_t r = 0; r < rows; ++r) {
        if (width == 1) {
          objects[r][name] = values[r];
          continue;
        }
        nlohmann::json a = nlohmann::json::array();
        for (hsize_t k = 0; k < width; ++k) a.push_back(values[r * width + k]);
        objects[r][name] = std::move(a);
      }
    };
    if (cls == H5T_INTEGER && H5Tget_sign(type) == H5T_SGN_NONE) {
      put(h5::read_column<std::uint64_t>(ds, H5T_NATIVE_UINT64));
    } else if (cls == H5T_INTEGER) {
      put(h5::read_column<std::int64_t>(ds, H5T_NATIVE_INT64));
    } else if (cls == H5T_FLOAT) {
      auto v = h5::read_column<double>(ds, H5T_NATIVE_DOUBLE);
      if (H5Tget_size(type) == 4)
        for (auto& x : v) x = shortest_f32(x);
      put(v);
    }  // other classes are not dictionary fields (docs/telemetry.md): not part of a command
  }
  std::vector<std::string> out;
  out.reserve(rows);
  for (const auto& o : objects) out.push_back(o.dump());
  return out;
}

void read_events(hid_t file, ExperimentInputs& in) {
  if (!h5::link_exists(file, "/events")) return;
  Handle top = open_group(file, "/events");
  for (const auto& name : h5::child_names(top)) {
    const std::string path = "/events/" + name;
    Handle g = open_group(file, path);
    if (!h5::has_attr(g, "tag")) continue;
    const auto tag = static_cast<std::uint8_t>(h5::read_attr_i64(g, "tag"));
    const auto tai = column<std::int64_t>(g, path, "time_tai_ns", H5T_NATIVE_INT64);
    const auto sclk = column<std::uint64_t>(g, path, "sclk_ticks", H5T_NATIVE_UINT64);
    if (sclk.size() != tai.size())
      throw ProductError(path + "/sclk_ticks and time_tai_ns differ in length");
    if (tag == kExperimentEventType) {
      const auto start = column<std::uint8_t>(g, path, "start", H5T_NATIVE_UINT8);
      const auto id = column<std::uint16_t>(g, path, "experiment_id", H5T_NATIVE_UINT16);
      const auto kind = column<std::uint8_t>(g, path, "kind", H5T_NATIVE_UINT8);
      if (start.size() != tai.size() || id.size() != tai.size() || kind.size() != tai.size())
        throw ProductError(path + ": start, experiment_id and kind differ in length");
      for (std::size_t i = 0; i < tai.size(); ++i)
        in.markers.push_back({tai[i], sclk[i], start[i] != 0, id[i], kind[i]});
      continue;
    }
    const std::string short_name = name.rfind("EVENT_", 0) == 0 ? name.substr(6) : name;
    const auto fields = fields_json(g, path, tai.size());
    for (std::size_t i = 0; i < tai.size(); ++i)
      in.commands.push_back({short_name, tag, tai[i], sclk[i], i, fields[i]});
  }
}

void read_hk(hid_t file, ExperimentInputs& in) {
  if (!h5::link_exists(file, "/telemetry")) return;
  Handle top = open_group(file, "/telemetry");
  for (const auto& name : h5::child_names(top)) {
    const std::string path = "/telemetry/" + name;
    Handle g = open_group(file, path);
    if (!h5::has_attr(g, "apid") || h5::read_attr_i64(g, "apid") != kHkApid ||
        h5::has_attr(g, "tag"))
      continue;
    const auto tai = column<std::int64_t>(g, path, "time_tai_ns", H5T_NATIVE_INT64);
    const auto sclk = column<std::uint64_t>(g, path, "sclk_ticks", H5T_NATIVE_UINT64);
    const auto mode = column<std::uint8_t>(g, path, "mode", H5T_NATIVE_UINT8);
    const auto id = column<std::uint16_t>(g, path, "experiment_id", H5T_NATIVE_UINT16);
    if (sclk.size() != tai.size() || mode.size() != tai.size() || id.size() != tai.size())
      throw ProductError(path +
                         ": time_tai_ns, sclk_ticks, mode and experiment_id differ in length");
    for (std::size_t i = 0; i < tai.size(); ++i) in.hk.push_back({tai[i], sclk[i], mode[i], id[i]});
  }
}

// One fully written column with the attributes every product column carries.
template <typename T>
void write_column(hid_t group, const std::string& name, hid_t type, const std::vector<T>& values,
                  const std::string& units, const std::string& long_name) {
  h5::write_fixed(group, name, type, values.data(), values.size());
  Handle ds = h5::dataset_handle(H5Dopen2(group, name.c_str(), H5P_DEFAULT), name);
  h5::write_attr_string(ds, "units", units);
  h5::write_attr_string(ds, "long_name", long_name);
  if (name.find("tai_ns") != std::string::npos) h5::write_attr_string(ds, "epoch", kTaiEpoch);
}

void write_strings(hid_t group, const std::string& name, const std::vector<std::string>& values,
                   const std::string& long_name, std::size_t min_width = kNameBytes) {
  std::size_t width = min_width;
  for (const auto& v : values) width = std::max(width, v.size());
  std::vector<char> buf(std::max<std::size_t>(values.size(), 1) * width, '\0');
  for (std::size_t i = 0; i < values.size(); ++i)
    std::memcpy(&buf[i * width], values[i].data(), values[i].size());
  Handle type = h5::string_type(width);
  h5::write_fixed(group, name, type, buf.data(), values.size());
  Handle ds = h5::dataset_handle(H5Dopen2(group, name.c_str(), H5P_DEFAULT), name);
  h5::write_attr_string(ds, "units", "1");
  h5::write_attr_string(ds, "long_name", long_name);
}

std::vector<std::string> strings(hid_t group, const std::string& group_path,
                                 const std::string& name) {
  Handle ds = open_dataset(group, group_path, name);
  return h5::read_strings(ds);
}

}  // namespace

ExperimentInputs read_inputs(hid_t file, std::int64_t pass_start_tai_ns,
                             std::int64_t pass_stop_tai_ns) {
  ExperimentInputs in;
  in.pass_start_tai_ns = pass_start_tai_ns;
  in.pass_stop_tai_ns = pass_stop_tai_ns;
  read_events(file, in);
  read_hk(file, in);
  return in;
}

void write(hid_t file, const std::vector<Experiment>& experiments) {
  Handle root = h5::group_handle(H5Gcreate2(file, kRoot, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                                 std::string("cannot create ") + kRoot);
  h5::write_attr_i64(root, "count", static_cast<std::int64_t>(experiments.size()));
  h5::write_attr_string(root, "kinds",
                        "1 settle, 2 penetrometer, 3 vibration, 4 gas jet, 5 bead impact, "
                        "6 coupon, 0 unknown (ICD 0x050 EXPERIMENT kind)");
  h5::write_attr_string(root, "bounds",
                        "event: its EXPERIMENT start/stop event; hk: first/last HK sample in "
                        "experiment mode with its experiment_id; neighbour: the nearest "
                        "EXPERIMENT event of another experiment (instant excluded); pass: the "
                        "pass coverage");
  std::vector<std::uint16_t> id;
  std::vector<std::uint8_t> kind, start_lost, stop_lost;
  std::vector<std::int64_t> start_tai, stop_tai;
  std::vector<std::uint64_t> start_sclk, stop_sclk, first_command, command_count;
  std::vector<std::string> kind_name, start_bound, stop_bound;
  std::vector<std::uint32_t> c_experiment;
  std::vector<std::uint16_t> c_id;
  std::vector<std::uint8_t> c_type;
  std::vector<std::int64_t> c_tai;
  std::vector<std::uint64_t> c_sclk, c_row;
  std::vector<std::string> c_name, c_fields;
  for (std::size_t i = 0; i < experiments.size(); ++i) {
    const auto& e = experiments[i];
    id.push_back(e.experiment_id);
    kind.push_back(e.kind);
    kind_name.emplace_back(experiment_kind_name(e.kind));
    start_tai.push_back(e.start_tai_ns);
    stop_tai.push_back(e.stop_tai_ns);
    start_sclk.push_back(e.start_sclk_ticks);
    stop_sclk.push_back(e.stop_sclk_ticks);
    start_lost.push_back(e.start_lost ? 1 : 0);
    stop_lost.push_back(e.stop_lost ? 1 : 0);
    start_bound.emplace_back(experiment_bound_name(e.start_bound));
    stop_bound.emplace_back(experiment_bound_name(e.stop_bound));
    first_command.push_back(c_tai.size());
    command_count.push_back(e.commands.size());
    for (const auto& c : e.commands) {
      c_experiment.push_back(static_cast<std::uint32_t>(i));
      c_id.push_back(e.experiment_id);
      c_type.push_back(c.type);
      c_name.push_back(c.name);
      c_tai.push_back(c.t_tai_ns);
      c_sclk.push_back(c.sclk_ticks);
      c_row.push_back(c.event_row);
      c_fields.push_back(c.fields_json);
    }
  }
  write_column(root, "experiment_id", H5T_NATIVE_UINT16, id, "1", "experiment id (ICD 0x050)");
  write_column(root, "kind", H5T_NATIVE_UINT8, kind, "1",
               "1 settle, 2 penetrometer, 3 vibration, 4 gas jet, 5 bead impact, 6 coupon, "
               "0 unknown");
  write_strings(root, "kind_name", kind_name, "name of kind");
  write_column(root, "start_tai_ns", H5T_NATIVE_INT64, start_tai, "ns", "start (TAI)");
  write_column(root, "stop_tai_ns", H5T_NATIVE_INT64, stop_tai, "ns", "stop (TAI)");
  write_column(root, "start_sclk_ticks", H5T_NATIVE_UINT64, start_sclk, "2^-16 s",
               "SCLK of what the start rests on (0: the pass start)");
  write_column(root, "stop_sclk_ticks", H5T_NATIVE_UINT64, stop_sclk, "2^-16 s",
               "SCLK of what the stop rests on (0: the pass end)");
  write_column(root, "start_lost", H5T_NATIVE_UINT8, start_lost, "1",
               "1: no EXPERIMENT start event arrived; start is a bound");
  write_column(root, "stop_lost", H5T_NATIVE_UINT8, stop_lost, "1",
               "1: no EXPERIMENT stop event arrived; stop is a bound");
  write_strings(root, "start_bound", start_bound, "what the start rests on");
  write_strings(root, "stop_bound", stop_bound, "what the stop rests on");
  write_column(root, "first_command", H5T_NATIVE_UINT64, first_command, "1",
               "row of its first command in /experiments/commands");
  write_column(root, "command_count", H5T_NATIVE_UINT64, command_count, "1",
               "device commands between start and stop");

  Handle cmd = h5::group_handle(H5Gcreate2(root, "commands", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                                std::string("cannot create ") + kCommands);
  h5::write_attr_i64(cmd, "count", static_cast<std::int64_t>(c_tai.size()));
  write_column(cmd, "experiment_index", H5T_NATIVE_UINT32, c_experiment, "1",
               "row of its experiment in /experiments");
  write_column(cmd, "experiment_id", H5T_NATIVE_UINT16, c_id, "1", "experiment id");
  write_column(cmd, "event_type", H5T_NATIVE_UINT8, c_type, "1", "EVENT type (ICD 0x050)");
  write_strings(cmd, "event_name", c_name, "EVENT type name: the stream /events/EVENT_<name>");
  write_column(cmd, "time_tai_ns", H5T_NATIVE_INT64, c_tai, "ns", "generation time (TAI)");
  write_column(cmd, "sclk_ticks", H5T_NATIVE_UINT64, c_sclk, "2^-16 s", "spacecraft clock");
  write_column(cmd, "event_row", H5T_NATIVE_UINT64, c_row, "1",
               "row of the event in /events/EVENT_<event_name>");
  write_strings(cmd, "fields", c_fields, "the event's fields, raw values, as a JSON object", 2);
}

std::optional<std::vector<Experiment>> read(hid_t file) {
  if (!h5::link_exists(file, kRoot)) return std::nullopt;
  const std::string r = kRoot, c = kCommands;
  Handle root = open_group(file, r);
  const auto id = column<std::uint16_t>(root, r, "experiment_id", H5T_NATIVE_UINT16);
  const auto kind = column<std::uint8_t>(root, r, "kind", H5T_NATIVE_UINT8);
  const auto start_tai = column<std::int64_t>(root, r, "start_tai_ns", H5T_NATIVE_INT64);
  const auto stop_tai = column<std::int64_t>(root, r, "stop_tai_ns", H5T_NATIVE_INT64);
  const auto start_sclk = column<std::uint64_t>(root, r, "start_sclk_ticks", H5T_NATIVE_UINT64);
  const auto stop_sclk = column<std::uint64_t>(root, r, "stop_sclk_ticks", H5T_NATIVE_UINT64);
  const auto start_lost = column<std::uint8_t>(root, r, "start_lost", H5T_NATIVE_UINT8);
  const auto stop_lost = column<std::uint8_t>(root, r, "stop_lost", H5T_NATIVE_UINT8);
  const auto start_bound = strings(root, r, "start_bound");
  const auto stop_bound = strings(root, r, "stop_bound");
  const std::size_t n = id.size();
  for (std::size_t size :
       {kind.size(), start_tai.size(), stop_tai.size(), start_sclk.size(), stop_sclk.size(),
        start_lost.size(), stop_lost.size(), start_bound.size(), stop_bound.size()})
    if (size != n) throw ProductError(r + ": columns differ in length");
  std::vector<Experiment> out(n);
  try {
    for (std::size_t i = 0; i < n; ++i) {
      auto& e = out[i];
      e.experiment_id = id[i];
      e.kind = kind[i];
      e.start_tai_ns = start_tai[i];
      e.stop_tai_ns = stop_tai[i];
      e.start_sclk_ticks = start_sclk[i];
      e.stop_sclk_ticks = stop_sclk[i];
      e.start_lost = start_lost[i] != 0;
      e.stop_lost = stop_lost[i] != 0;
      e.start_bound = experiment_bound_from_name(start_bound[i]);
      e.stop_bound = experiment_bound_from_name(stop_bound[i]);
    }
  } catch (const std::invalid_argument& e) {
    throw ProductError(r + "/start_bound or stop_bound: " + e.what());
  }
  Handle cmd = open_group(file, c);
  const auto c_exp = column<std::uint32_t>(cmd, c, "experiment_index", H5T_NATIVE_UINT32);
  const auto c_type = column<std::uint8_t>(cmd, c, "event_type", H5T_NATIVE_UINT8);
  const auto c_name = strings(cmd, c, "event_name");
  const auto c_tai = column<std::int64_t>(cmd, c, "time_tai_ns", H5T_NATIVE_INT64);
  const auto c_sclk = column<std::uint64_t>(cmd, c, "sclk_ticks", H5T_NATIVE_UINT64);
  const auto c_row = column<std::uint64_t>(cmd, c, "event_row", H5T_NATIVE_UINT64);
  const auto c_fields = strings(cmd, c, "fields");
  const std::size_t m = c_exp.size();
  for (std::size_t size :
       {c_type.size(), c_name.size(), c_tai.size(), c_sclk.size(), c_row.size(), c_fields.size()})
    if (size != m) throw ProductError(c + ": columns differ in length");
  for (std::size_t k = 0; k < m; ++k) {
    if (c_exp[k] >= n)
      throw ProductError(c + "/experiment_index row " + std::to_string(k) + " is " +
                         std::to_string(c_exp[k]) + ", past the " + std::to_string(n) +
                         " experiments");
    out[c_exp[k]].commands.push_back(
        {c_name[k], c_type[k], c_tai[k], c_sclk[k], c_row[k], c_fields[k]});
  }
  return out;
}

}  // namespace aosat::products::experiment_table
