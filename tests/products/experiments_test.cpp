// derive_experiments: EVENT_EXPERIMENT start/stop pairs into experiments with their device
// commands; lost starts and stops bounded by HK (mode 2), by the neighbouring experiments'
// events, or by the pass; out-of-order arrival, duplicates, an id used twice.
#include "aosat/products/experiments.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <random>

using namespace aosat::products;

namespace {

// Times in milliseconds of TAI; SCLK is a distinct, increasing function of the time so a test
// sees which sample an end rests on.
constexpr std::int64_t ns(std::int64_t ms) {
  return ms * 1'000'000;
}
constexpr std::uint64_t sclk(std::int64_t ms) {
  return 5'000'000 + static_cast<std::uint64_t>(ms);
}

ExperimentMarker start(std::int64_t ms, std::uint16_t id, std::uint8_t kind) {
  return {ns(ms), sclk(ms), true, id, kind};
}
ExperimentMarker stop(std::int64_t ms, std::uint16_t id, std::uint8_t kind) {
  return {ns(ms), sclk(ms), false, id, kind};
}
DeviceEvent command(std::int64_t ms, const std::string& name, std::uint8_t type, std::uint64_t row,
                    const std::string& fields) {
  return {name, type, ns(ms), sclk(ms), row, fields};
}
HkMark hk(std::int64_t ms, std::uint8_t mode, std::uint16_t id) {
  return {ns(ms), sclk(ms), mode, id};
}
ExperimentCommand as_command(const DeviceEvent& e) {
  return {e.name, e.type, e.t_tai_ns, e.sclk_ticks, e.row, e.fields_json};
}

ExperimentInputs pass(std::int64_t first_ms, std::int64_t last_ms) {
  ExperimentInputs in;
  in.pass_start_tai_ns = ns(first_ms);
  in.pass_stop_tai_ns = ns(last_ms);
  return in;
}

std::vector<std::string> command_names(const Experiment& e) {
  std::vector<std::string> out;
  for (const auto& c : e.commands) out.push_back(c.name);
  return out;
}

}  // namespace

TEST_CASE("kind names are those of the ICD, unknown otherwise", "[experiments]") {
  CHECK(std::string(experiment_kind_name(1)) == "settle");
  CHECK(std::string(experiment_kind_name(2)) == "penetrometer");
  CHECK(std::string(experiment_kind_name(3)) == "vibration");
  CHECK(std::string(experiment_kind_name(4)) == "gas_jet");
  CHECK(std::string(experiment_kind_name(5)) == "bead_impact");
  CHECK(std::string(experiment_kind_name(6)) == "coupon");
  CHECK(std::string(experiment_kind_name(0)) == "unknown");
  CHECK(std::string(experiment_kind_name(7)) == "unknown");
  for (auto b : {ExperimentBound::kEvent, ExperimentBound::kHk, ExperimentBound::kNeighbour,
                 ExperimentBound::kPass})
    CHECK(experiment_bound_from_name(experiment_bound_name(b)) == b);
  CHECK_THROWS_WITH(experiment_bound_from_name("guess"),
                    Catch::Contains("unknown experiment bound 'guess'"));
}

TEST_CASE("a start/stop pair is one experiment holding the commands between them, ends included",
          "[experiments]") {
  auto in = pass(0, 10'000);
  in.markers = {start(1000, 7, 3), stop(5000, 7, 3)};
  const auto before = command(500, "VIBRATOR", 1, 0, R"({"id":1})");
  const auto at_start = command(1000, "VIBRATOR", 1, 1, R"({"id":2})");
  const auto inside = command(3000, "DOOR", 5, 0, R"({"open":1})");
  const auto at_stop = command(5000, "GASJET", 2, 0, R"({"tank_pa":600.0,"valve_open_ms":50})");
  const auto after = command(6000, "BEAD", 3, 0, R"({"index":0})");
  in.commands = {before, at_start, inside, at_stop, after};

  const auto out = derive_experiments(in);
  REQUIRE(out.size() == 1);
  Experiment expect;
  expect.experiment_id = 7;
  expect.kind = 3;
  expect.start_tai_ns = 1'000'000'000;
  expect.stop_tai_ns = 5'000'000'000;
  expect.start_sclk_ticks = 5'001'000;
  expect.stop_sclk_ticks = 5'005'000;
  expect.commands = {as_command(at_start), as_command(inside), as_command(at_stop)};
  CHECK(out[0] == expect);
  CHECK_FALSE(out[0].start_lost);
  CHECK_FALSE(out[0].stop_lost);
  CHECK(out[0].start_bound == ExperimentBound::kEvent);
  CHECK(out[0].stop_bound == ExperimentBound::kEvent);
}

TEST_CASE("a lost stop rests on the last HK sample in experiment mode with the id",
          "[experiments]") {
  auto in = pass(0, 10'000);
  in.markers = {start(1000, 9, 2)};
  in.hk = {hk(0, 1, 0), hk(2000, 2, 9), hk(3000, 2, 9),
           hk(4000, 3, 9),  // downlink mode: the experiment is not running any more
           hk(5000, 2, 0)};
  in.commands = {command(2500, "PEN_CMD", 4, 0, "{}"), command(3500, "DOOR", 5, 0, "{}")};
  const auto out = derive_experiments(in);
  REQUIRE(out.size() == 1);
  CHECK(out[0].experiment_id == 9);
  CHECK(out[0].kind == 2);
  CHECK(out[0].start_tai_ns == ns(1000));
  CHECK(out[0].start_bound == ExperimentBound::kEvent);
  CHECK(out[0].stop_lost);
  CHECK_FALSE(out[0].start_lost);
  CHECK(out[0].stop_bound == ExperimentBound::kHk);
  CHECK(out[0].stop_tai_ns == ns(3000));
  CHECK(out[0].stop_sclk_ticks == sclk(3000));
  CHECK(command_names(out[0]) == std::vector<std::string>{"PEN_CMD"});

  SECTION("without HK it rests on the pass end") {
    in.hk.clear();
    const auto e = derive_experiments(in).at(0);
    CHECK(e.stop_bound == ExperimentBound::kPass);
    CHECK(e.stop_tai_ns == ns(10'000));
    CHECK(e.stop_sclk_ticks == 0);
    CHECK(command_names(e) == std::vector<std::string>{"PEN_CMD", "DOOR"});
  }
  SECTION("without HK and with a later experiment it rests on that one's start, exclusive") {
    in.hk.clear();
    in.markers.push_back(start(6000, 10, 1));
    in.markers.push_back(stop(8000, 10, 1));
    in.commands.push_back(command(6000, "LIGHT", 8, 0, "{}"));
    const auto out2 = derive_experiments(in);
    REQUIRE(out2.size() == 2);
    CHECK(out2[0].experiment_id == 9);
    CHECK(out2[0].stop_bound == ExperimentBound::kNeighbour);
    CHECK(out2[0].stop_tai_ns == ns(6000));
    CHECK(out2[0].stop_sclk_ticks == sclk(6000));
    CHECK(command_names(out2[0]) == std::vector<std::string>{"PEN_CMD", "DOOR"});
    CHECK(out2[1].experiment_id == 10);
    CHECK_FALSE(out2[1].start_lost);
    CHECK(command_names(out2[1]) == std::vector<std::string>{"LIGHT"});
  }
  SECTION("HK after the next experiment's start does not stretch it") {
    in.markers.push_back(start(3500, 11, 1));
    in.markers.push_back(stop(9000, 11, 1));
    in.hk.push_back(hk(3200, 2, 9));
    in.hk.push_back(hk(4500, 2, 9));  // contradicts one-at-a-time: after the neighbour, ignored
    const auto e = derive_experiments(in).at(0);
    CHECK(e.stop_bound == ExperimentBound::kHk);
    CHECK(e.stop_tai_ns == ns(3200));
  }
}

TEST_CASE("a lost start rests on the first HK sample in experiment mode with the id",
          "[experiments]") {
  auto in = pass(0, 10'000);
  in.markers = {stop(5000, 4, 5)};
  in.hk = {hk(1000, 2, 3), hk(2000, 2, 4), hk(3000, 2, 4), hk(4000, 2, 4)};
  in.commands = {command(1500, "BEAD", 3, 0, "{}"), command(2000, "BEAD", 3, 1, "{}"),
                 command(4999, "BEAD", 3, 2, "{}")};
  const auto out = derive_experiments(in);
  // Id 3 was seen only in HK: listed too (both ends lost, kind unknown).
  REQUIRE(out.size() == 2);
  const auto& e = out[1];
  CHECK(e.experiment_id == 4);
  CHECK(e.kind == 5);  // from the stop event
  CHECK(e.start_lost);
  CHECK_FALSE(e.stop_lost);
  CHECK(e.start_bound == ExperimentBound::kHk);
  CHECK(e.start_tai_ns == ns(2000));
  CHECK(e.start_sclk_ticks == sclk(2000));
  CHECK(e.stop_tai_ns == ns(5000));
  CHECK(e.commands.size() == 2);
  CHECK(e.commands[0].event_row == 1);
  CHECK(e.commands[1].event_row == 2);
  CHECK(out[0].experiment_id == 3);
  CHECK(out[0].kind == 0);
  CHECK(out[0].start_lost);
  CHECK(out[0].stop_lost);
  CHECK(out[0].start_tai_ns == ns(1000));
  CHECK(out[0].stop_tai_ns == ns(1000));

  SECTION("without HK it rests on the previous experiment's stop, exclusive") {
    in.hk.clear();
    in.markers.push_back(start(0, 3, 1));
    in.markers.push_back(stop(1000, 3, 1));
    in.commands.push_back(command(1000, "DOOR", 5, 0, "{}"));
    const auto out2 = derive_experiments(in);
    REQUIRE(out2.size() == 2);
    CHECK(out2[0].experiment_id == 3);
    CHECK(command_names(out2[0]) == std::vector<std::string>{"DOOR"});
    CHECK(out2[1].start_bound == ExperimentBound::kNeighbour);
    CHECK(out2[1].start_tai_ns == ns(1000));
    CHECK(out2[1].start_sclk_ticks == sclk(1000));
    CHECK(command_names(out2[1]) == std::vector<std::string>{"BEAD", "BEAD", "BEAD"});
  }
  SECTION("without HK or an earlier experiment it rests on the pass start") {
    in.hk.clear();
    const auto e2 = derive_experiments(in).at(0);
    CHECK(e2.start_bound == ExperimentBound::kPass);
    CHECK(e2.start_tai_ns == 0);
    CHECK(e2.start_sclk_ticks == 0);
    CHECK(e2.commands.size() == 3);
  }
}

TEST_CASE("an id used twice is two experiments, a repeated start closes the first",
          "[experiments]") {
  auto in = pass(0, 10'000);
  in.markers = {start(1000, 5, 1), stop(2000, 5, 1), start(3000, 5, 1), stop(4000, 5, 1)};
  in.commands = {command(1500, "DOOR", 5, 0, R"({"open":1})"),
                 command(2500, "DOOR", 5, 1, R"({"open":0})"),
                 command(3500, "LIGHT", 8, 0, R"({"laser_mask":1,"led_mask":0})")};
  auto out = derive_experiments(in);
  REQUIRE(out.size() == 2);
  CHECK(out[0].start_tai_ns == ns(1000));
  CHECK(out[0].stop_tai_ns == ns(2000));
  CHECK(out[1].start_tai_ns == ns(3000));
  CHECK(out[1].stop_tai_ns == ns(4000));
  REQUIRE(out[0].commands.size() == 1);
  CHECK(out[0].commands[0].fields_json == R"({"open":1})");
  CHECK(command_names(out[1]) == std::vector<std::string>{"LIGHT"});  // 2500: between the two

  in.markers.erase(in.markers.begin() + 1);  // the first stop was lost
  out = derive_experiments(in);
  REQUIRE(out.size() == 2);
  CHECK(out[0].stop_lost);
  CHECK(out[0].stop_bound == ExperimentBound::kNeighbour);
  CHECK(out[0].stop_tai_ns == ns(3000));
  CHECK(command_names(out[0]) == std::vector<std::string>{"DOOR", "DOOR"});
  CHECK_FALSE(out[1].start_lost);
  CHECK_FALSE(out[1].stop_lost);
  CHECK(command_names(out[1]) == std::vector<std::string>{"LIGHT"});
}

TEST_CASE("arrival order does not matter: playback out of order gives the time-ordered table",
          "[experiments]") {
  auto in = pass(0, 20'000);
  in.markers = {start(1000, 1, 1), stop(3000, 1, 1),   start(4000, 2, 3),
                stop(9000, 2, 3),  stop(12'000, 3, 4), start(14'000, 4, 5)};
  for (int k = 0; k < 20; ++k)
    in.commands.push_back(command(500 + 1000 * k, "VIBRATOR", 1, static_cast<std::uint64_t>(k),
                                  "{\"id\":" + std::to_string(k % 12) + "}"));
  // HK says experiment 3 ran from 10 s to 12 s; id 0 (none) otherwise.
  for (int k = 0; k < 20; ++k) in.hk.push_back(hk(1000 * k, 2, k >= 10 && k <= 12 ? 3 : 0));
  const auto ordered = derive_experiments(in);
  REQUIRE(ordered.size() == 4);
  CHECK(ordered[0].experiment_id == 1);
  CHECK(ordered[1].experiment_id == 2);
  CHECK(ordered[2].experiment_id == 3);
  CHECK(ordered[2].start_bound == ExperimentBound::kHk);  // first HK of id 3 after 9000: 10000
  CHECK(ordered[2].start_tai_ns == ns(10'000));
  CHECK(ordered[3].experiment_id == 4);
  CHECK(ordered[3].stop_bound == ExperimentBound::kPass);
  CHECK(ordered[3].stop_tai_ns == ns(20'000));
  CHECK(ordered[0].commands.size() == 2);  // 1500, 2500
  CHECK(ordered[1].commands.size() == 5);  // 4500 .. 8500
  CHECK(ordered[2].commands.size() == 2);  // 10500, 11500
  CHECK(ordered[3].commands.size() == 6);  // 14500 .. 19500

  std::mt19937 rng(11);
  for (int trial = 0; trial < 5; ++trial) {
    auto shuffled = in;
    std::shuffle(shuffled.markers.begin(), shuffled.markers.end(), rng);
    std::shuffle(shuffled.commands.begin(), shuffled.commands.end(), rng);
    std::shuffle(shuffled.hk.begin(), shuffled.hk.end(), rng);
    CHECK(derive_experiments(shuffled) == ordered);
  }
}

TEST_CASE("duplicate events (re-dumps, real-time and recorded copies) count once",
          "[experiments]") {
  auto in = pass(0, 10'000);
  in.markers = {start(1000, 8, 6), stop(4000, 8, 6)};
  in.commands = {command(2000, "VIBRATOR", 1, 0, R"({"id":1,"on":1})"),
                 // a second vibrator switched on in the same SCLK tick: not a duplicate
                 command(2000, "VIBRATOR", 1, 1, R"({"id":2,"on":1})")};
  const auto once = derive_experiments(in);
  auto twice = in;
  twice.markers.push_back(stop(4000, 8, 6));
  twice.markers.push_back(start(1000, 8, 6));
  auto copy = in.commands[0];
  copy.row = 7;  // the copy has a row of its own in the stream
  twice.commands.push_back(copy);
  const auto out = derive_experiments(twice);
  REQUIRE(out.size() == 1);
  CHECK_FALSE(out[0].start_lost);
  CHECK_FALSE(out[0].stop_lost);
  REQUIRE(out[0].commands.size() == 2);
  CHECK(out[0].commands[0].fields_json == R"({"id":1,"on":1})");
  CHECK(out[0].commands[0].event_row == 0);  // the first of the copies
  CHECK(out[0].commands[1].fields_json == R"({"id":2,"on":1})");
  CHECK(out == once);
}

TEST_CASE("an experiment seen only in HK is listed per run of HK samples, kind unknown",
          "[experiments]") {
  auto in = pass(0, 10'000);
  in.hk = {hk(1000, 2, 12), hk(2000, 2, 12), hk(3000, 2, 12), hk(4000, 1, 0),
           hk(5000, 2, 12), hk(6000, 2, 12), hk(7000, 2, 12)};
  // An EXPERIMENT event between 5000 and 6000 (another experiment, both of its ends known)
  // splits the second run as well.
  in.markers = {start(5400, 13, 2), stop(5600, 13, 2)};
  in.commands = {command(2500, "DOOR", 5, 0, "{}"), command(3500, "DOOR", 5, 1, "{}"),
                 command(5500, "PEN_CMD", 4, 0, "{}"), command(6500, "LIGHT", 8, 0, "{}")};
  const auto out = derive_experiments(in);
  REQUIRE(out.size() == 4);
  CHECK(out[0].experiment_id == 12);
  CHECK(out[0].kind == 0);
  CHECK(out[0].start_lost);
  CHECK(out[0].stop_lost);
  CHECK(out[0].start_bound == ExperimentBound::kHk);
  CHECK(out[0].stop_bound == ExperimentBound::kHk);
  CHECK(out[0].start_tai_ns == ns(1000));
  CHECK(out[0].stop_tai_ns == ns(3000));
  CHECK(out[0].start_sclk_ticks == sclk(1000));
  CHECK(out[0].stop_sclk_ticks == sclk(3000));
  CHECK(command_names(out[0]) == std::vector<std::string>{"DOOR"});
  CHECK(out[1].experiment_id == 12);
  CHECK(out[1].start_tai_ns == ns(5000));
  CHECK(out[1].stop_tai_ns == ns(5000));
  CHECK(out[1].commands.empty());
  CHECK(out[2].experiment_id == 13);
  CHECK(command_names(out[2]) == std::vector<std::string>{"PEN_CMD"});
  CHECK(out[3].experiment_id == 12);
  CHECK(out[3].start_tai_ns == ns(6000));
  CHECK(out[3].stop_tai_ns == ns(7000));
  CHECK(command_names(out[3]) == std::vector<std::string>{"LIGHT"});
}

TEST_CASE("no events and no experiment HK: no experiments, nothing invented", "[experiments]") {
  auto in = pass(0, 10'000);
  in.hk = {hk(0, 3, 44), hk(1000, 1, 0)};  // downlink mode with a stale id: not an experiment
  in.commands = {command(500, "DOOR", 5, 0, "{}")};
  CHECK(derive_experiments(in).empty());
  CHECK(derive_experiments(ExperimentInputs{}).empty());
}
