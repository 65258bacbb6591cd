// `aosat experiments` end to end through the executable: emulate -> ingest (product and
// catalogue) -> experiments, text and --json, against the emulator's truth (every EVENT it sent,
// truth.json "events"); a second pass whose re-dump holds the start but not the stop of the
// experiment; and the exit codes and messages for bad input.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "run_process.hpp"

using aosat::testing::run;
using aosat::testing::scratch_dir;
using aosat::testing::slurp;
using nlohmann::json;

namespace {

const std::string kAosat = AOSAT_EXE;

// ICD 0x050: the fields of each EVENT type, in packet order (the emulator's truth lists the
// values in this order; the product names them from the dictionary: the two cross-check).
const std::map<std::string, std::vector<std::string>> kEventFields = {
    {"VIBRATOR", {"id", "on", "freq_hz", "amplitude_um"}},
    {"GASJET", {"valve_open_ms", "tank_pa"}},
    {"BEAD", {"index", "cmd_speed_mps", "gate_speed_mps"}},
    {"PEN_CMD", {"target_mm", "speed_mm_s"}},
    {"DOOR", {"open"}},
    {"SPIN_CMD", {"target_rpm"}},
    {"LIGHT", {"led_mask", "laser_mask"}},
};
const char* const kKindNames[] = {"unknown", "settle",      "penetrometer", "vibration",
                                  "gas_jet", "bead_impact", "coupon"};

struct TruthEvent {
  std::string name;  // without "EVENT_"
  std::uint64_t sclk_ticks;
  std::int64_t t_tai_ns;
  json values;
};

// The events of the truth as a receiver keeps them: once per (stream, SCLK), in SCLK order (no
// clock jump in these passes, so SCLK order is time order).
std::vector<TruthEvent> truth_events(const json& truth) {
  std::map<std::pair<std::uint64_t, std::string>, TruthEvent> unique;
  for (const auto& e : truth.at("events")) {
    const std::string stream = e.at("stream");
    const std::uint64_t sclk = e.at("sclk_ticks");
    unique.emplace(std::make_pair(sclk, stream),
                   TruthEvent{stream.substr(6), sclk, e.at("t_tai_ns"), e.at("values")});
  }
  std::vector<TruthEvent> out;
  for (auto& [_, e] : unique) out.push_back(std::move(e));
  return out;
}

// The command fields the product lists equal the values the emulator sent (f32 compared as f32).
void check_command(const json& got, const TruthEvent& sent) {
  INFO("command " << sent.name << " at SCLK " << sent.sclk_ticks << ": " << got.dump());
  CHECK(got.at("event_name") == sent.name);
  CHECK(got.at("sclk_ticks") == sent.sclk_ticks);
  // TAI from the time correlation of the pass, extrapolated back to the recording: within 1 ms.
  CHECK(std::llabs(got.at("time_tai_ns").get<std::int64_t>() - sent.t_tai_ns) < 1'000'000);
  const auto& names = kEventFields.at(sent.name);
  REQUIRE(got.at("fields").size() == names.size());
  REQUIRE(sent.values.size() == names.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    INFO("field " << names[i]);
    CHECK(static_cast<float>(got.at("fields").at(names[i]).get<double>()) ==
          static_cast<float>(sent.values[i].get<double>()));
  }
}

json experiments_json(const std::string& input, const std::filesystem::path& dir,
                      const std::vector<std::string>& extra = {}) {
  std::vector<std::string> argv = {kAosat, "experiments", input, "--json"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  const auto r = run(argv, dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  return json::parse(r.out);
}

// Lines of the text output that contain every one of the given pieces.
std::size_t lines_with(const std::string& text, const std::vector<std::string>& pieces) {
  std::size_t n = 0, pos = 0;
  while (pos < text.size()) {
    const auto end = std::min(text.find('\n', pos), text.size());
    const std::string line = text.substr(pos, end - pos);
    bool all = true;
    for (const auto& p : pieces) all = all && line.find(p) != std::string::npos;
    n += all ? 1 : 0;
    pos = end + 1;
  }
  return n;
}

}  // namespace

TEST_CASE(
    "aosat experiments lists the emulated experiment and its commands as the emulator sent "
    "them, from the product and from the catalogue",
    "[cli][experiments][truth]") {
  const auto dir = scratch_dir("experiments");
  const std::string cadu = (dir / "pass.cadu").string();
  const std::string h5 = (dir / "pass.h5").string();
  const std::string cat = (dir / "cat.sqlite").string();
  const std::string truth_file = (dir / "truth.json").string();
  REQUIRE(run({kAosat, "emulate", "--out", cadu, "--duration", "30", "--seed", "5", "--truth",
               truth_file, "--quiet"},
              dir)
              .exit_code == 0);
  REQUIRE(
      run({kAosat, "ingest", cadu, "--out", h5, "--catalogue", cat, "--quiet"}, dir).exit_code ==
      0);

  // The truth: one EXPERIMENT start and one stop of the same id, the device events between.
  const auto events = truth_events(json::parse(slurp(truth_file)));
  std::vector<TruthEvent> starts, stops, inside;
  for (const auto& e : events)
    if (e.name == "EXPERIMENT") (e.values[0] == 1 ? starts : stops).push_back(e);
  REQUIRE(starts.size() == 1);
  REQUIRE(stops.size() == 1);
  const auto& start = starts[0];
  const auto& stop = stops[0];
  REQUIRE(start.values[1] == stop.values[1]);
  for (const auto& e : events)
    if (e.name != "EXPERIMENT" && e.sclk_ticks >= start.sclk_ticks &&
        e.sclk_ticks <= stop.sclk_ticks)
      inside.push_back(e);
  REQUIRE(inside.size() >= 5);  // LIGHT, PEN_CMD, VIBRATOR on/off, BEAD, GASJET, DOOR

  const json p = experiments_json(h5, dir);
  CHECK(p.at("source") == "product");
  REQUIRE(p.at("passes").size() == 1);
  const json& pass = p["passes"][0];
  CHECK(pass.at("pass_id") == "EMU-S5-P1");
  CHECK(pass.at("complete") == true);
  CHECK(pass.at("experiments_stored") == true);
  REQUIRE(pass.at("experiments").size() == 1);
  const json& e = pass["experiments"][0];
  CHECK(e.at("experiment_id") == start.values[1]);
  CHECK(e.at("kind") == start.values[2]);
  CHECK(e.at("kind_name") == kKindNames[start.values[2].get<int>()]);
  CHECK(e.at("start_lost") == false);
  CHECK(e.at("stop_lost") == false);
  CHECK(e.at("start_bound") == "event");
  CHECK(e.at("stop_bound") == "event");
  CHECK(e.at("start_sclk_ticks") == start.sclk_ticks);
  CHECK(e.at("stop_sclk_ticks") == stop.sclk_ticks);
  CHECK(std::llabs(e.at("start_tai_ns").get<std::int64_t>() - start.t_tai_ns) < 1'000'000);
  CHECK(std::llabs(e.at("stop_tai_ns").get<std::int64_t>() - stop.t_tai_ns) < 1'000'000);
  CHECK(e.at("duration_s").get<double>() ==
        Approx(double(stop.t_tai_ns - start.t_tai_ns) * 1e-9).margin(1e-3));
  REQUIRE(e.at("commands").size() == inside.size());
  for (std::size_t i = 0; i < inside.size(); ++i) check_command(e["commands"][i], inside[i]);

  // The catalogue holds the same table (UTC from what it recorded for the pass).
  const json c = experiments_json(cat, dir);
  CHECK(c.at("source") == "catalogue");
  REQUIRE(c.at("passes").size() == 1);
  CHECK(c["passes"][0].at("pass_id") == "EMU-S5-P1");
  CHECK(c["passes"][0].at("experiments") == pass.at("experiments"));

  // Text: the table row and one line per command, in time order.
  for (const std::string& input : {h5, cat}) {
    const auto t = run({kAosat, "experiments", input}, dir);
    INFO(t.out << t.err);
    CHECK(t.exit_code == 0);
    CHECK(t.out.find("pass EMU-S5-P1: 1 experiment") != std::string::npos);
    const std::string kind =
        std::to_string(e["kind"].get<int>()) + " " + e["kind_name"].get<std::string>();
    CHECK(lines_with(t.out, {kind, e["start_utc"], e["stop_utc"], "event"}) == 1);
    CHECK(t.out.find("experiment " + std::to_string(e["experiment_id"].get<int>()) +
                     " (index 0): " + std::to_string(inside.size()) + " commands") !=
          std::string::npos);
    std::size_t pos = 0;
    for (const auto& cmd : e["commands"]) {
      const auto at = t.out.find(cmd["time_utc"].get<std::string>(), pos);
      REQUIRE(at != std::string::npos);
      const auto eol = t.out.find('\n', at);
      CHECK(t.out.substr(at, eol - at).find(cmd["event_name"].get<std::string>()) !=
            std::string::npos);
      pos = eol;
    }
  }
  std::filesystem::remove_all(dir);
}

TEST_CASE(
    "a second pass that re-dumps only the start lists the experiment with its stop lost "
    "(bounded by the pass end) and a catalogue lists both passes",
    "[cli][experiments][truth]") {
  const auto dir = scratch_dir("experiments-lost");
  const std::string cat = (dir / "cat.sqlite").string();
  for (const std::string pass : {"1", "2"}) {
    std::vector<std::string> emulate = {
        kAosat,   "emulate", "--out",   (dir / ("p" + pass + ".cadu")).string(), "--duration", "30",
        "--seed", "5",       "--truth", (dir / ("t" + pass + ".json")).string(), "--quiet"};
    if (pass == "2") emulate.push_back("--second-pass");
    REQUIRE(run(emulate, dir).exit_code == 0);
    REQUIRE(run({kAosat, "ingest", (dir / ("p" + pass + ".cadu")).string(), "--out",
                 (dir / ("p" + pass + ".h5")).string(), "--catalogue", cat, "--quiet"},
                dir)
                .exit_code == 0);
  }
  // Pass 2 re-dumps the first 30 % of each store queue (emulator redump_fraction): the
  // EXPERIMENT start and the first commands, not the stop.
  const auto events = truth_events(json::parse(slurp(dir / "t2.json")));
  REQUIRE(!events.empty());
  REQUIRE(events.front().name == "EXPERIMENT");
  REQUIRE(events.front().values[0] == 1);
  std::vector<TruthEvent> after;
  for (const auto& ev : events) {
    REQUIRE(!(ev.name == "EXPERIMENT" && ev.values[0] == 0));  // the premise: no stop sent
    if (ev.name != "EXPERIMENT") after.push_back(ev);
  }
  REQUIRE(!after.empty());

  const std::string h5 = (dir / "p2.h5").string();
  const json info = json::parse(run({kAosat, "info", h5, "--json"}, dir).out);
  const json p = experiments_json(h5, dir);
  REQUIRE(p["passes"].size() == 1);
  REQUIRE(p["passes"][0]["experiments"].size() == 1);
  const json& e = p["passes"][0]["experiments"][0];
  CHECK(e["experiment_id"] == events.front().values[1]);
  CHECK(e["kind"] == events.front().values[2]);
  CHECK(e["start_lost"] == false);
  CHECK(e["start_sclk_ticks"] == events.front().sclk_ticks);
  // Pass 2 is an orbit later: its time correlation reaches back 1.5 h to the recording.
  CHECK(std::llabs(e["start_tai_ns"].get<std::int64_t>() - events.front().t_tai_ns) < 20'000'000);
  CHECK(e["stop_lost"] == true);
  CHECK(e["stop_bound"] == "pass");  // no HK in experiment mode, no later EXPERIMENT event
  CHECK(e["stop_tai_ns"] == info["coverage"]["stop_tai_ns"]);
  CHECK(e["stop_sclk_ticks"] == 0);
  REQUIRE(e["commands"].size() == after.size());
  for (std::size_t i = 0; i < after.size(); ++i) {
    CHECK(e["commands"][i]["event_name"] == after[i].name);
    CHECK(e["commands"][i]["sclk_ticks"] == after[i].sclk_ticks);
  }
  const auto text = run({kAosat, "experiments", h5}, dir);
  CHECK(text.exit_code == 0);
  CHECK(lines_with(text.out, {"event", "LOST (pass)"}) == 1);

  // The catalogue: both passes, oldest first; --pass picks one.
  const json c = experiments_json(cat, dir);
  REQUIRE(c["passes"].size() == 2);
  CHECK(c["passes"][0]["pass_id"] == "EMU-S5-P1");
  CHECK(c["passes"][0]["experiments"][0]["stop_lost"] == false);
  CHECK(c["passes"][1]["pass_id"] == "EMU-S5-P2");
  CHECK(c["passes"][1]["experiments"] == p["passes"][0]["experiments"]);
  const json one = experiments_json(cat, dir, {"--pass", "EMU-S5-P2"});
  REQUIRE(one["passes"].size() == 1);
  CHECK(one["passes"][0]["pass_id"] == "EMU-S5-P2");
  std::filesystem::remove_all(dir);
}

TEST_CASE("aosat experiments: exit 2 on bad usage, 1 with a message naming a bad input",
          "[cli][experiments]") {
  const auto dir = scratch_dir("experiments-errors");
  auto r = run({kAosat, "experiments", "--help"}, dir);
  CHECK(r.exit_code == 0);
  CHECK(r.out.rfind("usage: aosat experiments", 0) == 0);
  r = run({kAosat, "experiments"}, dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("aosat experiments: no pass product or catalogue given") != std::string::npos);
  r = run({kAosat, "experiments", "a.h5", "--frobnicate"}, dir);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("unknown option '--frobnicate'") != std::string::npos);
  r = run({kAosat, "experiments", "a.h5", "b.h5"}, dir);
  CHECK(r.exit_code == 2);
  r = run({kAosat, "experiments", "a.h5", "--pass"}, dir);
  CHECK(r.exit_code == 2);

  const std::string missing = (dir / "nope.h5").string();
  r = run({kAosat, "experiments", missing}, dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err == "aosat experiments: cannot open '" + missing + "': No such file or directory\n");

  const std::string junk = (dir / "junk.sqlite").string();
  std::ofstream(junk) << "neither HDF5 nor SQLite, whatever the name says\n";
  r = run({kAosat, "experiments", junk}, dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err == "aosat experiments: cannot read '" + junk +
                     "': neither a pass product (HDF5) nor a catalogue (SQLite)\n");

  // A product cut short (a copy that did not finish): HDF5 signature, unreadable body.
  const std::string cadu = (dir / "p.cadu").string();
  const std::string h5 = (dir / "p.h5").string();
  const std::string cat = (dir / "cat.sqlite").string();
  REQUIRE(run({kAosat, "emulate", "--out", cadu, "--duration", "2", "--quiet"}, dir).exit_code ==
          0);
  REQUIRE(
      run({kAosat, "ingest", cadu, "--out", h5, "--catalogue", cat, "--quiet"}, dir).exit_code ==
      0);
  const std::string cut = (dir / "cut.h5").string();
  {
    const std::string bytes = slurp(h5);
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, 4096);
  }
  r = run({kAosat, "experiments", cut}, dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err.rfind("aosat experiments: cannot open product '" + cut + "'", 0) == 0);

  // A pass that is not there.
  r = run({kAosat, "experiments", cat, "--pass", "NO-SUCH-PASS"}, dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err == "aosat experiments: catalogue '" + cat + "' has no pass 'NO-SUCH-PASS'\n");
  r = run({kAosat, "experiments", h5, "--pass", "NO-SUCH-PASS"}, dir);
  CHECK(r.exit_code == 1);
  CHECK(r.err.find("holds pass 'EMU-S1-P1', not 'NO-SUCH-PASS'") != std::string::npos);
  std::filesystem::remove_all(dir);
}
