// ConsoleModel (services/consoled): memory bounded by its capacities whatever the pass length,
// values in physical units, views sorted by time, experiments and events from the event streams,
// a seek back or a new pass clearing what would otherwise be shown twice, incremental live
// updates without repeats, and images served as PNG with a clear error for corrupt ones.
#include <catch2/catch.hpp>

#include <opencv2/imgcodecs.hpp>

#include "aosat/console/model.hpp"
#include "aosat/ingest/telemetry_decoder.hpp"

using namespace aosat;
using nlohmann::json;

namespace {

constexpr std::int64_t kT0 = 850435200'000'000'000LL;  // 2026-12-13T12:00:00 TAI
constexpr double kJ2000UnixS = 946728000.0;

const ingest::TelemetryDictionary& dict() {
  static const auto d = ingest::TelemetryDictionary::embedded_default();
  return d;
}
const ingest::StreamDef& stream(const std::string& name) {
  const auto* s = dict().find_stream(name);
  REQUIRE(s);
  return *s;
}

ingest::Sample sample_of(const ingest::StreamDef& def, std::int64_t t, double raw) {
  ingest::Sample s;
  s.t_tai_ns = t;
  for (const auto& f : def.fields)
    for (std::uint32_t i = 0; i < f.count; ++i) {
      if (f.type == ingest::ScalarType::kF32 || f.type == ingest::ScalarType::kF64)
        s.values.emplace_back(raw);
      else if (f.type == ingest::ScalarType::kI8 || f.type == ingest::ScalarType::kI16 ||
               f.type == ingest::ScalarType::kI32 || f.type == ingest::ScalarType::kI64)
        s.values.emplace_back(static_cast<std::int64_t>(raw));
      else
        s.values.emplace_back(static_cast<std::uint64_t>(raw));
    }
  return s;
}

template <class F>
std::optional<console::ViewError> view_error(F f) {
  try {
    f();
  } catch (const console::ViewError& e) {
    return e;
  }
  return std::nullopt;
}

double unix_s(std::int64_t t_tai) {
  return kJ2000UnixS + static_cast<double>(t_tai - 37'000'000'000LL) * 1e-9;
}

}  // namespace

TEST_CASE("the model's memory is bounded by its capacities, not by the pass length",
          "[console][model]") {
  console::Capacities cap;
  cap.values_per_stream = 4000;
  cap.images_per_camera = 3;
  cap.coverage_bins = 16;  // 1 s bins: the pass below spans 266 s
  console::ConsoleModel m(dict().streams(), cap);
  const auto& pen = stream("PEN");
  const std::size_t cols = pen.value_count();
  const std::size_t held_max = cap.values_per_stream / cols;
  ingest::DecodedImage img;
  img.width = 64;
  img.height = 48;
  img.bytes.assign(64 * 48, 7);
  std::size_t bytes_after_fill = 0;
  for (int round = 0; round < 10; ++round) {
    for (std::size_t i = 0; i < held_max; ++i) {
      const std::int64_t t = kT0 + static_cast<std::int64_t>((round * held_max + i) * 20'000'000);
      m.add_sample(pen, sample_of(pen, t, 1.0), 7, 0, 0);
    }
    img.image_no = static_cast<std::uint32_t>(round);
    img.camera = static_cast<std::uint8_t>(round % 2);
    m.add_image(img, 7, 0);
    if (round == 5) bytes_after_fill = m.bytes_held();  // every ring full by now
  }
  const json streams = m.streams();
  const auto it = std::find_if(streams.begin(), streams.end(),
                               [](const json& s) { return s["name"] == "PEN"; });
  REQUIRE(it != streams.end());
  CHECK((*it)["held"] == held_max);
  CHECK((*it)["received"] == 10 * held_max);
  CHECK(m.images().size() == 6);  // 3 per camera, 2 cameras
  // Four more ring-fulls of samples and images: not one byte more held.
  CHECK(m.bytes_held() == bytes_after_fill);
  // The oldest rows went: the view starts at the last round's first sample.
  const json v = m.samples("PEN", {"force_n"}, std::nullopt, std::nullopt, 0);
  CHECK(v["t"].size() == held_max);
  CHECK(v["t"][0].get<double>() ==
        Approx(unix_s(kT0 + static_cast<std::int64_t>(9 * held_max * 20'000'000))).epsilon(1e-12));
}

TEST_CASE("samples come back in physical units, sorted by time, with their units",
          "[console][model]") {
  console::ConsoleModel m(dict().streams(), {});
  const auto& hk = stream("HK");
  // temp_c is i16 x 0.01 in the dictionary: raw 2345 is 23.45 degC.
  const auto* temp = [&]() -> const ingest::FieldDef* {
    for (const auto& f : hk.fields)
      if (f.name == "temp_c") return &f;
    return nullptr;
  }();
  REQUIRE(temp);
  // Delivered out of order (a store playback after real time): the view is in time order.
  m.add_sample(hk, sample_of(hk, kT0 + 2'000'000'000, 2345), 1, 0, 0);
  m.add_sample(hk, sample_of(hk, kT0, 1000), 1, 0, 0);
  const json v = m.samples("HK", {"temp_c[4]"}, std::nullopt, std::nullopt, 100);
  REQUIRE(v["t"].size() == 2);
  CHECK(v["t"][0].get<double>() < v["t"][1].get<double>());
  CHECK(v["columns"][0]["unit"] == temp->unit);
  CHECK(v["columns"][0]["values"][0].get<double>() == Approx(1000 * temp->scale));
  CHECK(v["columns"][0]["values"][1].get<double>() == Approx(2345 * temp->scale));
  // A range: only the second sample.
  const json r = m.samples("HK", {"temp_c[4]"}, kT0 + 1, std::nullopt, 100);
  CHECK(r["t"].size() == 1);
}

TEST_CASE("an unknown stream or field is a 404 naming it", "[console][model]") {
  console::ConsoleModel m(dict().streams(), {});
  try {
    m.samples("NOPE", {}, std::nullopt, std::nullopt, 10);
    FAIL("no error");
  } catch (const console::ViewError& e) {
    CHECK(e.status == 404);
    CHECK(e.message.find("unknown stream 'NOPE'") != std::string::npos);
    CHECK(e.message.find("PEN") != std::string::npos);  // the known ones are listed
  }
  try {
    m.samples("PEN", {"torque"}, std::nullopt, std::nullopt, 10);
    FAIL("no error");
  } catch (const console::ViewError& e) {
    CHECK(e.status == 404);
    CHECK(e.message == "stream 'PEN' has no field 'torque'");
  }
}

TEST_CASE("experiments and events come from the event streams", "[console][model]") {
  console::ConsoleModel m(dict().streams(), {});
  const auto& exp = stream("EVENT_EXPERIMENT");
  ingest::Sample start, stop;
  start.t_tai_ns = kT0 + 5'000'000'000;
  start.values = {std::uint64_t{1}, std::uint64_t{12}, std::uint64_t{2}};
  stop.t_tai_ns = kT0 + 65'000'000'000;
  stop.values = {std::uint64_t{0}, std::uint64_t{12}, std::uint64_t{2}};
  m.add_sample(exp, start, 1, 0, 0);
  m.add_sample(exp, stop, 1, 0, 0);
  const json tl = m.timeline();
  REQUIRE(tl["experiments"].size() == 1);
  CHECK(tl["experiments"][0]["id"] == 12);
  CHECK(tl["experiments"][0]["kind_name"] == "penetrometer");
  CHECK(tl["experiments"][0]["stop"].get<double>() - tl["experiments"][0]["start"].get<double>() ==
        Approx(60.0));
  REQUIRE(tl["events"].size() == 2);
  CHECK(tl["events"][0]["text"] == "start=1 experiment_id=12 kind=2");
}

TEST_CASE("live updates carry each row once; a seek back or a new pass clears the telemetry",
          "[console][model]") {
  console::ConsoleModel m(dict().streams(), {});
  const auto& pen = stream("PEN");
  for (int i = 0; i < 10; ++i)
    m.add_sample(pen, sample_of(pen, kT0 + i * 20'000'000LL, i), 5, 1000 + i, 0);
  console::ConsoleModel::Cursor c;
  json u = m.live_update({"PEN"}, c, 1000);
  REQUIRE(u["streams"]["PEN"]["t"].size() == 10);
  CHECK(u["streams"]["PEN"]["published_ms"][9].get<double>() == Approx(1009e-6));
  u = m.live_update({"PEN"}, c, 1000);
  CHECK_FALSE(u["streams"].contains("PEN"));  // nothing new: nothing sent
  m.add_sample(pen, sample_of(pen, kT0 + 10 * 20'000'000LL, 10), 5, 0, 0);
  u = m.live_update({"PEN"}, c, 1000);
  CHECK(u["streams"]["PEN"]["t"].size() == 1);

  console::ReplayState r;
  r.pass_id = 5;
  r.cursor_ns = kT0 + 200'000'000;
  m.set_replay(r);
  CHECK(m.samples("PEN", {}, std::nullopt, std::nullopt, 0)["t"].size() == 11);
  r.cursor_ns = kT0;  // seek back 0.2 s: within the tolerance, nothing cleared
  m.set_replay(r);
  CHECK(m.samples("PEN", {}, std::nullopt, std::nullopt, 0)["t"].size() == 11);
  r.cursor_ns = kT0 + 60'000'000'000LL;
  m.set_replay(r);
  r.cursor_ns = kT0;  // back a minute: the replayed samples would be shown twice
  m.set_replay(r);
  CHECK(m.samples("PEN", {}, std::nullopt, std::nullopt, 0)["t"].empty());

  m.add_sample(pen, sample_of(pen, kT0, 1), 5, 0, 0);
  m.add_sample(pen, sample_of(pen, kT0, 1), 6, 0, 0);  // another pass id: a new pass
  CHECK(m.samples("PEN", {}, std::nullopt, std::nullopt, 0)["t"].size() == 1);
  CHECK(m.summary()["pass_id"] == 6);
}

TEST_CASE("images are served as PNG; corrupt ones are a clear 422", "[console][model]") {
  console::ConsoleModel m(dict().streams(), {});
  ingest::DecodedImage raw;
  raw.camera = 2;
  raw.image_no = 41;
  raw.width = 16;
  raw.height = 8;
  for (int i = 0; i < 16 * 8; ++i) raw.bytes.push_back(static_cast<std::uint8_t>(i * 2));
  m.add_image(raw, 1, 0);
  const auto png = m.image_png(2, 41);
  const cv::Mat back = cv::imdecode(png, cv::IMREAD_UNCHANGED);
  REQUIRE(back.rows == 8);
  REQUIRE(back.cols == 16);
  CHECK(back.at<std::uint8_t>(3, 5) == (3 * 16 + 5) * 2);
  CHECK(m.image_png(-1, -1) == png);  // the newest of any camera

  ingest::DecodedImage truncated = raw;
  truncated.image_no = 42;
  truncated.bytes.resize(100);
  m.add_image(truncated, 1, 0);
  try {
    m.image_png(2, 42);
    FAIL("no error");
  } catch (const console::ViewError& e) {
    CHECK(e.status == 422);
    CHECK(e.message == "image 42 of camera 2: raw mono8 16x8 needs 128 bytes, has 100");
  }
  ingest::DecodedImage jpeg = raw;
  jpeg.image_no = 43;
  jpeg.encoding = 2;
  jpeg.bytes = {0xFF, 0xD8, 0x00, 0x01};
  m.add_image(jpeg, 1, 0);
  const auto e43 = view_error([&] { m.image_png(2, 43); });
  REQUIRE(e43);
  CHECK(e43->status == 422);
  CHECK(e43->message == "image 43 of camera 2: the JPEG bytes cannot be decoded");
  const auto none = view_error([&] { m.image_png(3, -1); });
  REQUIRE(none);
  CHECK(none->status == 404);
}

TEST_CASE("the twin view gives telemetry against twin with residuals, force against depth",
          "[console][model][twin]") {
  console::ConsoleModel m(dict().streams(), {});
  const auto& exp = stream("EVENT_EXPERIMENT");
  ingest::Sample start, stop;
  start.t_tai_ns = kT0 + 10'000'000'000;
  start.values = {std::uint64_t{1}, std::uint64_t{4}, std::uint64_t{2}};
  stop.t_tai_ns = kT0 + 20'000'000'000;
  stop.values = {std::uint64_t{0}, std::uint64_t{4}, std::uint64_t{2}};
  m.add_sample(exp, start, 9, 0, 0);
  m.add_sample(exp, stop, 9, 0, 0);
  // 30 PEN rows 0.5 s apart from 5 s: 10 of them (10 .. 14.5 s) and 11 .. inside the experiment.
  for (int i = 0; i < 30; ++i) {
    const std::int64_t t = kT0 + 5'000'000'000LL + i * 500'000'000LL;
    const double depth = 0.001 * i, force = 0.2 * i;
    m.add_twin_sample({"pen_force", t, force, force - 0.01 * (i % 3), 0.02, "N"}, 9);
    m.add_twin_sample({"pen_extension", t, depth, depth, 1e-4, "m"}, 9);
  }
  m.add_twin_sample({"bed_height", kT0 + 12'000'000'000LL, -0.100, -0.102, 0.001, "m"}, 9);
  m.add_twin_sample({"pen_force", kT0, 99.0, 0.0, 0.0, "N"}, 10);  // another pass: dropped
  m.add_twin_run({4, "default", "fast", "pen_force rms 0.008 N", true, 61, 0.4, 0.008}, 9);

  const json all = m.twin(std::nullopt);
  REQUIRE(all["series"].size() == 3);
  const auto series = [&](const json& v, const std::string& name) {
    for (const auto& s : v["series"])
      if (s["name"] == name) return s;
    FAIL("no series " << name);
    return json();
  };
  const json force = series(all, "pen_force");
  REQUIRE(force["points"] == 30);
  CHECK(force["unit"] == "N");
  for (int i = 0; i < 30; ++i) {
    CHECK(force["residual"][i].get<double>() == Approx(0.01 * (i % 3)).margin(1e-12));
    CHECK(force["t"][i].get<double>() == Approx(unix_s(kT0 + 5'000'000'000LL + i * 500'000'000LL)));
  }
  // rms of 0, 0.01, 0.02 repeated: sqrt(0.0005 / 3).
  CHECK(force["rms_residual"].get<double>() == Approx(std::sqrt(0.0005 / 3.0)));
  CHECK(series(all, "bed_height")["residual"][0].get<double>() == Approx(0.002));
  const json& fd = all["force_depth"];
  REQUIRE(fd["depth_m"].size() == 30);
  CHECK(fd["depth_m"][7].get<double>() == Approx(0.007));
  CHECK(fd["observed_n"][7].get<double>() == Approx(1.4));
  CHECK(fd["twin_n"][7].get<double>() == Approx(1.39));
  CHECK(fd["residual_n"][7].get<double>() == Approx(0.01));
  REQUIRE(all["runs"].size() == 1);
  CHECK(all["runs"][0]["chi2_per_dof"] == 0.4);

  // One experiment: its span only (10 .. 20 s: rows 10 .. 29), its runs.
  const json e = m.twin(4u);
  CHECK(e["experiment"]["kind_name"] == "penetrometer");
  CHECK(series(e, "pen_force")["points"] == 20);
  CHECK(e["force_depth"]["depth_m"].size() == 20);
  CHECK(e["force_depth"]["depth_m"][0].get<double>() == Approx(0.010));
  REQUIRE(e["runs"].size() == 1);
  const auto err = view_error([&] { m.twin(5u); });
  REQUIRE(err);
  CHECK(err->status == 404);

  // A seek back in a replay clears the twin with the telemetry (the replay sends it again).
  console::ReplayState r;
  r.pass_id = 9;
  r.cursor_ns = kT0 + 20'000'000'000LL;
  m.set_replay(r);
  r.cursor_ns = kT0;
  m.set_replay(r);
  CHECK(m.twin(std::nullopt)["series"].empty());
}

TEST_CASE("the taxel map puts each SKIN taxel's force on the layout, twin where published",
          "[console][model][twin]") {
  console::ConsoleModel m(dict().streams(), {});
  m.set_taxel_layout({{0, "floor", -0.055, -0.05, -0.16},
                      {131, "floor", 0.055, 0.05, -0.16},
                      {132, "-Y wall", 0.0, -0.10, -0.155}});
  const auto& skin = stream("SKIN");
  // Scans at 1 s and 2 s: scale_un = 50 uN per LSB, fn[i] = 10 + i (+100 in the second).
  for (int k = 1; k <= 2; ++k) {
    ingest::Sample s;
    s.t_tai_ns = kT0 + k * 1'000'000'000LL;
    for (const auto& f : skin.fields)  // in the dictionary's order: n_taxels, scale_un, fn, ...
      for (std::uint32_t i = 0; i < f.count; ++i) {
        if (f.name == "scale_un")
          s.values.emplace_back(50.0);
        else if (f.name == "fn")
          s.values.emplace_back(std::int64_t{10 + static_cast<int>(i) + 100 * (k - 1)});
        else if (f.name == "n_taxels")
          s.values.emplace_back(std::uint64_t{142});
        else
          s.values.emplace_back(std::int64_t{0});
      }
    m.add_sample(skin, s, 3, 0, 0);
  }
  m.add_twin_sample({"taxel_normal_force[131]", kT0 + 2'000'000'000LL, 0.0, 0.0100, 0.001, "N"}, 3);
  const json newest = m.taxels(std::nullopt);
  CHECK(newest["t"].get<double>() == Approx(unix_s(kT0 + 2'000'000'000LL)));
  REQUIRE(newest["taxels"].size() == 3);
  CHECK(newest["taxels"][0]["observed_n"].get<double>() == Approx(110 * 50e-6));
  CHECK(newest["taxels"][0]["twin_n"].is_null());
  CHECK(newest["taxels"][1]["observed_n"].get<double>() == Approx(241 * 50e-6));
  CHECK(newest["taxels"][1]["twin_n"].get<double>() == Approx(0.0100));
  CHECK(newest["taxels"][1]["residual_n"].get<double>() == Approx(241 * 50e-6 - 0.0100));
  CHECK(newest["taxels"][2]["surface"] == "-Y wall");
  CHECK(newest["twin_available"] == true);
  // The scan nearest a time (the replay cursor).
  const json first = m.taxels(kT0 + 1'200'000'000LL);
  CHECK(first["taxels"][2]["observed_n"].get<double>() == Approx(142 * 50e-6));
}

TEST_CASE("bed profiles come back on their grid along the sheet, newest kept",
          "[console][model][twin]") {
  console::Capacities cap;
  cap.bed_profiles = 3;
  console::ConsoleModel m(dict().streams(), cap);
  for (std::uint32_t k = 0; k < 5; ++k)
    m.add_bed_profile({1 + static_cast<int>(k % 2),
                       kT0 + k * 1'000'000'000LL,
                       100 + k,
                       -0.04,
                       0.02,
                       {-0.1f, -0.11f, std::nanf(""), -0.12f}},
                      1);
  const json all = m.bed_profiles(std::nullopt);
  REQUIRE(all.size() == 3);
  CHECK(all[0]["image_no"] == 102);
  CHECK(all[2]["image_no"] == 104);
  CHECK(all[0]["s_m"][3].get<double>() == Approx(0.02));
  CHECK(all[0]["height_m"][1].get<double>() == Approx(-0.11));
  CHECK(all[0]["height_m"][2].is_null());  // not seen
  const json laser2 = m.bed_profiles(2);
  REQUIRE(laser2.size() == 1);
  CHECK(laser2[0]["image_no"] == 103);
  CHECK(laser2[0]["along"] == "x_m");
  console::ConsoleModel::Cursor c;
  CHECK(m.live_update({}, c, 10)["profiles_changed"] == true);
  CHECK(m.live_update({}, c, 10)["profiles_changed"] == false);
  // A track arriving after its frame: the page is told to redraw the overlays.
  CHECK(m.live_update({}, c, 10)["tracks_changed"] == false);
  m.add_track({1, 5, 0.0f, {kT0}, {10.0f}, {20.0f}});
  CHECK(m.live_update({}, c, 10)["tracks_changed"] == true);
}

TEST_CASE(
    "a replayed stored anomaly is the catalogue's row, listed once, and no change when repeated",
    "[console][model]") {
  console::ConsoleModel m(dict().streams(), {});
  products::Anomaly a;
  a.id = "EMU-1";
  a.severity = "critical";
  a.start_tai_ns = kT0;
  a.stop_tai_ns = kT0 + 1'000'000'000;
  a.message = "hot";
  m.set_catalogue_anomalies({{a, true, "ops", "catalogue"}}, "");
  m.add_dds_anomaly(a);  // as `aosat replay` republishes it
  const json first = m.anomalies();
  REQUIRE(first["anomalies"].size() == 1);
  CHECK(first["anomalies"][0]["acknowledged_by"] == "ops");
  CHECK(m.timeline()["anomalies"].size() == 1);
  m.add_dds_anomaly(a);  // the next round of a looping replay
  CHECK(m.anomalies()["version"] == first["version"]);
  a.value = 3.0;
  m.add_dds_anomaly(a);  // changed: redrawn
  CHECK(m.anomalies()["version"] != first["version"]);
}
