// The experiments table in the archive: PassProduct::finish() writes /experiments from the final
// event and HK rows (out-of-order arrival, a duplicate, a lost stop), read_summary reads it back
// exactly (and derives it from the streams of an unfinished product), Catalogue::record_pass
// stores it in experiments / experiment_commands, and a read-only catalogue returns it.
#include <hdf5.h>
#include <hdf5_hl.h>
#include <sqlite3.h>

#include <catch2/catch.hpp>
#include <cstring>
#include <fstream>

#include "aosat/products/catalogue.hpp"
#include "aosat/products/experiments.hpp"
#include "aosat/products/file_kind.hpp"
#include "aosat/products/pass_product.hpp"
#include "product_fixtures.hpp"

using namespace aosat;
using namespace aosat::products;
using ingest::FieldDef;
using ingest::ScalarType;

namespace {

// The ICD fields these tests need (HK 0x010 in part, EVENT 0x050 types 1, 5, 6).
std::vector<ingest::StreamDef> experiment_streams() {
  auto field = [](const char* name, ScalarType t, const char* unit = "1") {
    return FieldDef{name, t, 1, unit, 1.0, {}, {}, ""};
  };
  return {
      {"HK",
       0x010,
       std::nullopt,
       {field("mode", ScalarType::kU8), field("experiment_id", ScalarType::kU16),
        field("battery_v", ScalarType::kF32, "V")}},
      {"EVENT_VIBRATOR",
       0x050,
       std::uint8_t{1},
       {field("id", ScalarType::kU8), field("on", ScalarType::kU8),
        field("freq_hz", ScalarType::kF32, "Hz"), field("amplitude_um", ScalarType::kF32, "um")}},
      {"EVENT_DOOR", 0x050, std::uint8_t{5}, {field("open", ScalarType::kU8)}},
      {"EVENT_EXPERIMENT",
       0x050,
       std::uint8_t{6},
       {field("start", ScalarType::kU8), field("experiment_id", ScalarType::kU16),
        field("kind", ScalarType::kU8)}},
  };
}

constexpr std::int64_t kT0 = 850'435'200'000'000'000LL;  // 2026-12-13T12:00:00 TAI
std::int64_t tai(std::int64_t ms) {
  return kT0 + ms * 1'000'000;
}
std::uint64_t sclk(std::int64_t ms) {
  return 65536ull * 31'536'000 + static_cast<std::uint64_t>(ms);
}

ingest::Sample sample(std::int64_t ms, std::vector<ingest::FieldValue> values, std::uint8_t vc = 2,
                      std::uint16_t seq = 0) {
  ingest::Sample s;
  s.sclk_ticks = sclk(ms);
  s.t_tai_ns = tai(ms);
  s.from = {tai(ms) + 60'000'000'000LL, vc, vc != 0, seq};
  s.values = std::move(values);
  return s;
}

ingest::Sample experiment(std::int64_t ms, bool start, std::uint16_t id, std::uint8_t kind) {
  return sample(ms, {std::uint64_t{start ? 1u : 0u}, std::uint64_t{id}, std::uint64_t{kind}});
}
ingest::Sample vibrator(std::int64_t ms, bool on, float amplitude_um, std::uint8_t vc = 2,
                        std::uint16_t seq = 0) {
  return sample(
      ms, {std::uint64_t{3}, std::uint64_t{on ? 1u : 0u}, double{40.5f}, double{amplitude_um}}, vc,
      seq);
}
ingest::Sample door(std::int64_t ms, bool open) {
  return sample(ms, {std::uint64_t{open ? 1u : 0u}});
}
ingest::Sample housekeeping(std::int64_t ms, std::uint8_t mode, std::uint16_t id) {
  return sample(ms, {std::uint64_t{mode}, std::uint64_t{id}, double{7.5f}}, 0);
}

// Experiment 21 (vibration) from 1 s to 4 s with the vibrator switched on and off; experiment
// 22 (settle) from 6 s, its stop lost, HK in experiment mode with id 22 until 8 s. Added the
// way a pass delivers them: real-time HK first, playback later and out of order, and the
// vibrator-on event twice (its real-time and recorded copy, as the archiver may keep both).
void add_pass(PassProduct& p, const std::vector<ingest::StreamDef>& s) {
  const auto& hk = s[0];
  const auto& vib = s[1];
  const auto& dr = s[2];
  const auto& exp = s[3];
  for (std::int64_t ms : {6000, 7000, 8000}) p.add_sample(hk, housekeeping(ms, 2, 22));
  p.add_sample(hk, housekeeping(9000, 1, 0));
  p.add_sample(dr, door(7500, true));
  p.add_sample(exp, experiment(6000, true, 22, 1));
  p.add_sample(vib, vibrator(1500, true, 0.4875f, 0, 40));
  p.add_sample(vib, vibrator(3500, false, 0.1f));
  p.add_sample(exp, experiment(4000, false, 21, 3));
  p.add_sample(dr, door(4500, false));
  p.add_sample(vib, vibrator(1500, true, 0.4875f, 2, 41));
  p.add_sample(exp, experiment(1000, true, 21, 3));
}

// What the table must hold: rows of the final product are sorted by TAI (the two copies of the
// vibrator-on event are rows 0 and 1 of EVENT_VIBRATOR, the off event row 2).
std::vector<Experiment> expected() {
  Experiment a;
  a.experiment_id = 21;
  a.kind = 3;
  a.start_tai_ns = tai(1000);
  a.stop_tai_ns = tai(4000);
  a.start_sclk_ticks = sclk(1000);
  a.stop_sclk_ticks = sclk(4000);
  a.commands = {
      {"VIBRATOR", 1, tai(1500), sclk(1500), 0,
       R"({"amplitude_um":0.4875,"freq_hz":40.5,"id":3,"on":1})"},
      {"VIBRATOR", 1, tai(3500), sclk(3500), 2,
       R"({"amplitude_um":0.1,"freq_hz":40.5,"id":3,"on":0})"},
  };
  Experiment b;
  b.experiment_id = 22;
  b.kind = 1;
  b.start_tai_ns = tai(6000);
  b.start_sclk_ticks = sclk(6000);
  b.stop_tai_ns = tai(8000);
  b.stop_sclk_ticks = sclk(8000);
  b.stop_lost = true;
  b.stop_bound = ExperimentBound::kHk;
  b.commands = {{"DOOR", 5, tai(7500), sclk(7500), 1, R"({"open":1})"}};
  return {a, b};
}

template <typename T>
std::vector<T> read_ds(hid_t file, const std::string& path, hid_t type) {
  const hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  REQUIRE(ds >= 0);
  const hid_t sp = H5Dget_space(ds);
  std::vector<T> out(static_cast<std::size_t>(H5Sget_simple_extent_npoints(sp)));
  if (!out.empty()) REQUIRE(H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) >= 0);
  H5Sclose(sp);
  H5Dclose(ds);
  return out;
}

std::vector<std::string> read_strings(hid_t file, const std::string& path) {
  const hid_t ds = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  REQUIRE(ds >= 0);
  const hid_t ft = H5Dget_type(ds);
  const std::size_t width = H5Tget_size(ft);
  const hid_t sp = H5Dget_space(ds);
  const auto n = static_cast<std::size_t>(H5Sget_simple_extent_npoints(sp));
  std::vector<char> buf(n * width);
  if (n > 0) REQUIRE(H5Dread(ds, ft, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) >= 0);
  std::vector<std::string> out;
  for (std::size_t i = 0; i < n; ++i)
    out.emplace_back(&buf[i * width], strnlen(&buf[i * width], width));
  H5Sclose(sp);
  H5Tclose(ft);
  H5Dclose(ds);
  return out;
}

std::vector<std::string> sql_rows(const std::filesystem::path& db, const std::string& sql) {
  sqlite3* h = nullptr;
  REQUIRE(sqlite3_open_v2(db.c_str(), &h, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK);
  std::vector<std::string> rows;
  char* err = nullptr;
  const int rc = sqlite3_exec(
      h, sql.c_str(),
      [](void* out, int n, char** values, char**) {
        std::string row;
        for (int i = 0; i < n; ++i)
          row += (i ? "|" : "") + std::string(values[i] ? values[i] : "NULL");
        static_cast<std::vector<std::string>*>(out)->push_back(row);
        return 0;
      },
      &rows, &err);
  INFO((err ? err : ""));
  CHECK(rc == SQLITE_OK);
  sqlite3_free(err);
  sqlite3_close(h);
  return rows;
}

PassRecord record_of(const ProductSummary& s) {
  PassRecord r;
  r.pass_id = s.pass_id;
  r.start_tai_ns = s.start_tai_ns;
  r.stop_tai_ns = s.stop_tai_ns;
  r.station = s.station;
  r.product_path = s.path;
  r.status = "complete";
  return r;
}

}  // namespace

TEST_CASE("finish writes /experiments from the final rows; read_summary reads it back exactly",
          "[experiments][pass_product]") {
  const auto streams = experiment_streams();
  const auto path = testing::temp_path("experiments.h5");
  {
    PassProduct p(path, {"EXP-1", "lab", "test", "test", 37}, streams);
    add_pass(p, streams);
    p.finish();
  }
  const auto s = read_summary(path);
  CHECK(s.complete);
  CHECK(s.experiments_stored);
  CHECK(s.start_tai_ns == tai(1000));
  CHECK(s.stop_tai_ns == tai(9000));
  CHECK(s.experiments == expected());
  bool stored = false;
  CHECK(read_experiments(path, &stored) == expected());
  CHECK(stored);

  // The layout of docs/products.md, with the plain HDF5 C API.
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  CHECK(read_ds<std::uint16_t>(f, "/experiments/experiment_id", H5T_NATIVE_UINT16) ==
        std::vector<std::uint16_t>{21, 22});
  CHECK(read_ds<std::uint8_t>(f, "/experiments/kind", H5T_NATIVE_UINT8) ==
        std::vector<std::uint8_t>{3, 1});
  CHECK(read_strings(f, "/experiments/kind_name") ==
        std::vector<std::string>{"vibration", "settle"});
  CHECK(read_ds<std::int64_t>(f, "/experiments/start_tai_ns", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{tai(1000), tai(6000)});
  CHECK(read_ds<std::int64_t>(f, "/experiments/stop_tai_ns", H5T_NATIVE_INT64) ==
        std::vector<std::int64_t>{tai(4000), tai(8000)});
  CHECK(read_ds<std::uint8_t>(f, "/experiments/start_lost", H5T_NATIVE_UINT8) ==
        std::vector<std::uint8_t>{0, 0});
  CHECK(read_ds<std::uint8_t>(f, "/experiments/stop_lost", H5T_NATIVE_UINT8) ==
        std::vector<std::uint8_t>{0, 1});
  CHECK(read_strings(f, "/experiments/stop_bound") == std::vector<std::string>{"event", "hk"});
  CHECK(read_ds<std::uint64_t>(f, "/experiments/first_command", H5T_NATIVE_UINT64) ==
        std::vector<std::uint64_t>{0, 2});
  CHECK(read_ds<std::uint64_t>(f, "/experiments/command_count", H5T_NATIVE_UINT64) ==
        std::vector<std::uint64_t>{2, 1});
  CHECK(read_ds<std::uint32_t>(f, "/experiments/commands/experiment_index", H5T_NATIVE_UINT32) ==
        std::vector<std::uint32_t>{0, 0, 1});
  CHECK(read_strings(f, "/experiments/commands/event_name") ==
        std::vector<std::string>{"VIBRATOR", "VIBRATOR", "DOOR"});
  CHECK(read_ds<std::uint64_t>(f, "/experiments/commands/event_row", H5T_NATIVE_UINT64) ==
        std::vector<std::uint64_t>{0, 2, 1});
  CHECK(read_strings(f, "/experiments/commands/fields")[2] == R"({"open":1})");
  // event_row points at the event in its stream: EVENT_DOOR row 1 is the door opening at 7.5 s.
  CHECK(read_ds<std::int64_t>(f, "/events/EVENT_DOOR/time_tai_ns", H5T_NATIVE_INT64)[1] ==
        tai(7500));
  char epoch[64] = {0};
  CHECK(H5LTget_attribute_string(f, "/experiments/start_tai_ns", "epoch", epoch) >= 0);
  CHECK(std::string(epoch) == kTaiEpoch);
  long long count = -1;
  CHECK(H5LTget_attribute_long_long(f, "/experiments", "count", &count) >= 0);
  CHECK(count == 2);
  H5Fclose(f);
  std::filesystem::remove(path);
}

TEST_CASE("a product without experiments has an empty table", "[experiments][pass_product]") {
  const auto streams = testing::test_streams();  // no EXPERIMENT stream at all
  const auto path = testing::temp_path("no-experiments.h5");
  {
    PassProduct p(path, {"EXP-0", "lab", "test", "test", 37}, streams);
    for (int i = 0; i < 5; ++i) p.add_sample(streams[2], testing::door_sample(i));
    p.finish();
  }
  const auto s = read_summary(path);
  CHECK(s.experiments_stored);
  CHECK(s.experiments.empty());
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  CHECK(read_ds<std::uint16_t>(f, "/experiments/experiment_id", H5T_NATIVE_UINT16).empty());
  CHECK(read_strings(f, "/experiments/commands/fields").empty());
  H5Fclose(f);
  std::filesystem::remove(path);
}

TEST_CASE("an unfinished product has no table: its experiments are derived from the streams",
          "[experiments][pass_product]") {
  const auto streams = experiment_streams();
  const auto path = testing::temp_path("unfinished.h5");
  {
    PassProduct p(path, {"EXP-2", "lab", "test", "test", 37}, streams);
    add_pass(p, streams);
    p.flush();
  }  // no finish(): the staging layout, rows in arrival order
  const auto s = read_summary(path);
  CHECK_FALSE(s.complete);
  CHECK_FALSE(s.experiments_stored);
  // Rows are those of arrival order here: EVENT_VIBRATOR holds on (copy 1), off, on (copy 2);
  // EVENT_DOOR the 7.5 s then the 4.5 s door event.
  auto expect = expected();
  expect[0].commands[1].event_row = 1;
  expect[1].commands[0].event_row = 0;
  CHECK(s.experiments == expect);
  std::filesystem::remove(path);
}

TEST_CASE("the catalogue stores the experiments of a pass and returns them, also read-only",
          "[experiments][catalogue]") {
  const auto streams = experiment_streams();
  const auto product = testing::temp_path("cat-experiments.h5");
  const auto db = testing::temp_path("cat-experiments.sqlite");
  {
    PassProduct p(product, {"EXP-3", "lab", "test", "test", 37}, streams);
    add_pass(p, streams);
    p.finish();
  }
  const auto s = read_summary(product);
  {
    Catalogue cat(db);
    CHECK(cat.schema_version() == kCatalogueSchemaVersion);
    cat.record_pass(record_of(s), s);
    cat.record_pass(record_of(s), s);  // again: replaces, never duplicates
    CHECK(cat.experiments("EXP-3") == expected());
    CHECK(cat.experiments("no-such-pass").empty());
  }
  const Catalogue ro(db, CatalogueAccess::kReadOnly);
  CHECK(ro.experiments("EXP-3") == expected());
  // Plain SQL, as docs/catalogue.md shows it.
  CHECK(sql_rows(db,
                 "SELECT experiment_index, experiment_id, kind, kind_name, start_utc, stop_utc, "
                 "start_lost, stop_lost, start_bound, stop_bound, command_count FROM experiments "
                 "WHERE pass_id = 'EXP-3' ORDER BY experiment_index") ==
        std::vector<std::string>{
            "0|21|3|vibration|2026-12-13T11:59:24.000000000Z|2026-12-13T11:59:27.000000000Z|0|0|"
            "event|event|2",
            "1|22|1|settle|2026-12-13T11:59:29.000000000Z|2026-12-13T11:59:31.000000000Z|0|1|"
            "event|hk|1"});
  CHECK(sql_rows(db, "SELECT experiment_index, command_index, event_name, time_tai_ns - " +
                         std::to_string(kT0) +
                         ", json_extract(fields, '$.on'), json_extract(fields, '$.amplitude_um') "
                         "FROM experiment_commands WHERE pass_id = 'EXP-3' AND event_type = 1 "
                         "ORDER BY experiment_index, command_index") ==
        std::vector<std::string>{"0|0|VIBRATOR|1500000000|1|0.4875",
                                 "0|1|VIBRATOR|3500000000|0|0.1"});
  // Deleting the pass takes its experiments and commands with it.
  {
    sqlite3* h = nullptr;
    REQUIRE(sqlite3_open(db.c_str(), &h) == SQLITE_OK);
    CHECK(sqlite3_exec(h, "PRAGMA foreign_keys = ON; DELETE FROM passes WHERE id = 'EXP-3'",
                       nullptr, nullptr, nullptr) == SQLITE_OK);
    sqlite3_close(h);
  }
  CHECK(sql_rows(db, "SELECT COUNT(*) FROM experiments") == std::vector<std::string>{"0"});
  CHECK(sql_rows(db, "SELECT COUNT(*) FROM experiment_commands") == std::vector<std::string>{"0"});
  std::filesystem::remove(product);
  std::filesystem::remove(db);
}

TEST_CASE("a version 1 catalogue gains the experiments tables when opened for writing",
          "[experiments][catalogue]") {
  const auto db = testing::temp_path("v1.sqlite");
  {
    sqlite3* h = nullptr;
    REQUIRE(sqlite3_open(db.c_str(), &h) == SQLITE_OK);
    REQUIRE(sqlite3_exec(h,
                         "CREATE TABLE passes (id TEXT PRIMARY KEY, start_tai_ns INTEGER NOT NULL, "
                         "stop_tai_ns INTEGER NOT NULL, start_utc TEXT NOT NULL, stop_utc TEXT "
                         "NOT NULL, station TEXT NOT NULL, product_path TEXT NOT NULL, raw_path "
                         "TEXT NOT NULL, bytes INTEGER NOT NULL, frames INTEGER NOT NULL, packets "
                         "INTEGER NOT NULL, status TEXT NOT NULL); PRAGMA user_version = 1",
                         nullptr, nullptr, nullptr) == SQLITE_OK);
    sqlite3_close(h);
  }
  {
    // Read-only leaves it as it is, and says why there is nothing to list.
    const Catalogue ro(db, CatalogueAccess::kReadOnly);
    CHECK(ro.schema_version() == 1);
    CHECK_THROWS_WITH(ro.experiments("P"),
                      Catch::Contains(db.string()) && Catch::Contains("schema version 1"));
  }
  {
    Catalogue rw(db);
    CHECK(rw.schema_version() == kCatalogueSchemaVersion);
    CHECK(rw.experiments("P").empty());
  }
  std::filesystem::remove(db);
}

TEST_CASE("read-only opening names the file that is missing or no catalogue",
          "[experiments][catalogue]") {
  const auto missing = testing::temp_path("missing.sqlite");
  CHECK_THROWS_WITH(Catalogue(missing, CatalogueAccess::kReadOnly),
                    Catch::Contains(missing.string()));
  CHECK_FALSE(std::filesystem::exists(missing));  // not created
  const auto text = testing::temp_path("text.sqlite");
  std::ofstream(text) << "this is not a database, it is a text file of some length\n";
  CHECK_THROWS_WITH(Catalogue(text, CatalogueAccess::kReadOnly),
                    Catch::Contains(text.string()) && Catch::Contains("not a database"));
  CHECK(archive_file_kind(text) == ArchiveFileKind::kUnknown);
  CHECK(archive_file_kind(missing) == ArchiveFileKind::kMissing);
  const auto db = testing::temp_path("kind.sqlite");
  { Catalogue make(db); }
  CHECK(archive_file_kind(db) == ArchiveFileKind::kCatalogue);
  const auto h5 = testing::temp_path("kind.h5");
  { PassProduct p(h5, {"K", "lab", "t", "t", 37}, testing::test_streams()); }
  CHECK(archive_file_kind(h5) == ArchiveFileKind::kPassProduct);
  for (const auto& p : {text, db, h5}) std::filesystem::remove(p);
}
