#include "aosat/products/catalogue.hpp"

#include <sqlite3.h>

#include <map>
#include <stdexcept>

#include "aosat/products/time_format.hpp"

namespace aosat::products {

namespace {

// Version 3 (kCatalogueSchemaVersion). Times are TAI ns since 2000-01-01T12:00:00 TAI (integers,
// exact) plus UTC text for people. Counts are INTEGER (SQLite stores up to 2^63 - 1).
constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS passes (
  id            TEXT PRIMARY KEY,
  start_tai_ns  INTEGER NOT NULL,
  stop_tai_ns   INTEGER NOT NULL,
  start_utc     TEXT NOT NULL,
  stop_utc      TEXT NOT NULL,
  station       TEXT NOT NULL,
  product_path  TEXT NOT NULL,
  raw_path      TEXT NOT NULL,
  bytes         INTEGER NOT NULL,
  frames        INTEGER NOT NULL,
  packets       INTEGER NOT NULL,
  status        TEXT NOT NULL CHECK (status IN ('complete', 'incomplete'))
);
CREATE TABLE IF NOT EXISTS apids_seen (
  pass_id       TEXT NOT NULL REFERENCES passes(id) ON DELETE CASCADE,
  apid          INTEGER NOT NULL,
  stream        TEXT NOT NULL,
  packets       INTEGER NOT NULL,
  samples       INTEGER NOT NULL,
  first_tai_ns  INTEGER NOT NULL,
  last_tai_ns   INTEGER NOT NULL,
  PRIMARY KEY (pass_id, stream)
);
CREATE TABLE IF NOT EXISTS losses (
  pass_id  TEXT NOT NULL REFERENCES passes(id) ON DELETE CASCADE,
  cause    TEXT NOT NULL,
  count    INTEGER NOT NULL,
  PRIMARY KEY (pass_id, cause)
);
CREATE TABLE IF NOT EXISTS statistics (
  pass_id  TEXT NOT NULL REFERENCES passes(id) ON DELETE CASCADE,
  name     TEXT NOT NULL,
  value    INTEGER NOT NULL,
  PRIMARY KEY (pass_id, name)
);
CREATE INDEX IF NOT EXISTS passes_by_start ON passes(start_tai_ns);
CREATE INDEX IF NOT EXISTS apids_by_apid ON apids_seen(apid);
CREATE TABLE IF NOT EXISTS experiments (
  pass_id           TEXT NOT NULL REFERENCES passes(id) ON DELETE CASCADE,
  experiment_index  INTEGER NOT NULL,
  experiment_id     INTEGER NOT NULL,
  kind              INTEGER NOT NULL,
  kind_name         TEXT NOT NULL,
  start_tai_ns      INTEGER NOT NULL,
  stop_tai_ns       INTEGER NOT NULL,
  start_utc         TEXT NOT NULL,
  stop_utc          TEXT NOT NULL,
  start_sclk_ticks  INTEGER NOT NULL,
  stop_sclk_ticks   INTEGER NOT NULL,
  start_lost        INTEGER NOT NULL CHECK (start_lost IN (0, 1)),
  stop_lost         INTEGER NOT NULL CHECK (stop_lost IN (0, 1)),
  start_bound       TEXT NOT NULL CHECK (start_bound IN ('event', 'hk', 'neighbour', 'pass')),
  stop_bound        TEXT NOT NULL CHECK (stop_bound IN ('event', 'hk', 'neighbour', 'pass')),
  command_count     INTEGER NOT NULL,
  PRIMARY KEY (pass_id, experiment_index)
);
CREATE TABLE IF NOT EXISTS experiment_commands (
  pass_id           TEXT NOT NULL,
  experiment_index  INTEGER NOT NULL,
  command_index     INTEGER NOT NULL,
  experiment_id     INTEGER NOT NULL,
  event_type        INTEGER NOT NULL,
  event_name        TEXT NOT NULL,
  time_tai_ns       INTEGER NOT NULL,
  time_utc          TEXT NOT NULL,
  sclk_ticks        INTEGER NOT NULL,
  event_row         INTEGER NOT NULL,
  fields            TEXT NOT NULL,
  PRIMARY KEY (pass_id, experiment_index, command_index),
  FOREIGN KEY (pass_id, experiment_index) REFERENCES experiments(pass_id, experiment_index)
    ON DELETE CASCADE
);
CREATE INDEX IF NOT EXISTS experiments_by_id ON experiments(experiment_id);
CREATE INDEX IF NOT EXISTS experiments_by_start ON experiments(start_tai_ns);
CREATE TABLE IF NOT EXISTS anomalies (
  id                TEXT PRIMARY KEY,
  pass_id           TEXT NOT NULL REFERENCES passes(id) ON DELETE CASCADE,
  rule              TEXT NOT NULL,
  kind              TEXT NOT NULL,
  severity          TEXT NOT NULL CHECK (severity IN ('warning', 'critical')),
  stream            TEXT NOT NULL,
  field             TEXT NOT NULL,
  start_tai_ns      INTEGER NOT NULL,
  stop_tai_ns       INTEGER NOT NULL,
  start_utc         TEXT NOT NULL,
  stop_utc          TEXT NOT NULL,
  samples           INTEGER NOT NULL,
  value             REAL,
  limit_value       REAL,
  unit              TEXT NOT NULL,
  message           TEXT NOT NULL,
  acknowledged      INTEGER NOT NULL DEFAULT 0 CHECK (acknowledged IN (0, 1)),
  acknowledged_by   TEXT NOT NULL DEFAULT '',
  acknowledged_utc  TEXT NOT NULL DEFAULT ''
);
CREATE INDEX IF NOT EXISTS anomalies_by_pass ON anomalies(pass_id, start_tai_ns);
)sql";

class Statement {
 public:
  Statement(sqlite3* db, const char* sql, const std::string& where) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK)
      throw CatalogueError(where + ": cannot prepare statement: " + sqlite3_errmsg(db));
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  Statement& bind(int i, const std::string& v) {
    sqlite3_bind_text(stmt_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Statement& bind(int i, std::int64_t v) {
    sqlite3_bind_int64(stmt_, i, v);
    return *this;
  }
  Statement& bind(int i, std::uint64_t v) { return bind(i, static_cast<std::int64_t>(v)); }
  Statement& bind(int i, double v) {
    sqlite3_bind_double(stmt_, i, v);
    return *this;
  }
  // Runs to completion (writes) or returns true while rows remain (reads).
  bool step(const std::string& where) {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw CatalogueError(where + ": " + sqlite3_errmsg(db_));
  }
  void run(const std::string& where) {
    step(where);
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  std::int64_t i64(int col) const { return sqlite3_column_int64(stmt_, col); }
  double f64(int col) const { return sqlite3_column_double(stmt_, col); }
  std::string text(int col) const {
    const auto* p = sqlite3_column_text(stmt_, col);
    return p != nullptr ? reinterpret_cast<const char*>(p) : "";
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

constexpr const char* kPassColumns =
    "id, start_tai_ns, stop_tai_ns, start_utc, stop_utc, station, product_path, raw_path, bytes, "
    "frames, packets, status";

PassRecord pass_from_row(const Statement& s) {
  PassRecord r;
  r.pass_id = s.text(0);
  r.start_tai_ns = s.i64(1);
  r.stop_tai_ns = s.i64(2);
  r.start_utc = s.text(3);
  r.stop_utc = s.text(4);
  r.station = s.text(5);
  r.product_path = s.text(6);
  r.raw_path = s.text(7);
  r.bytes = static_cast<std::uint64_t>(s.i64(8));
  r.frames = static_cast<std::uint64_t>(s.i64(9));
  r.packets = static_cast<std::uint64_t>(s.i64(10));
  r.status = s.text(11);
  return r;
}

}  // namespace

struct Catalogue::Impl {
  std::string where;
  sqlite3* db = nullptr;

  Impl() = default;
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl() { sqlite3_close(db); }  // a no-op for nullptr

  void exec(const char* sql) const {
    char* err = nullptr;
    if (sqlite3_exec(db, sql, nullptr, nullptr, &err) != SQLITE_OK) {
      const std::string msg = err != nullptr ? err : "unknown error";
      sqlite3_free(err);
      throw CatalogueError(where + ": " + msg);
    }
  }
  void write_pass(PassRecord& r) const {
    if (r.status != "complete" && r.status != "incomplete")
      throw CatalogueError(where + ": pass '" + r.pass_id + "': status '" + r.status +
                           "' is neither complete nor incomplete");
    r.start_utc = tai_ns_to_utc_iso(r.start_tai_ns, r.tai_minus_utc_s);
    r.stop_utc = tai_ns_to_utc_iso(r.stop_tai_ns, r.tai_minus_utc_s);
    // Upsert (SQLite 3.24+) rather than INSERT OR REPLACE, which would delete the pass row and
    // with it (ON DELETE CASCADE) its child rows.
    Statement s(db,
                "INSERT INTO passes (id, start_tai_ns, stop_tai_ns, start_utc, stop_utc, station, "
                "product_path, raw_path, bytes, frames, packets, status) "
                "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12) "
                "ON CONFLICT(id) DO UPDATE SET start_tai_ns = ?2, stop_tai_ns = ?3, "
                "start_utc = ?4, stop_utc = ?5, station = ?6, product_path = ?7, raw_path = ?8, "
                "bytes = ?9, frames = ?10, packets = ?11, status = ?12",
                where);
    s.bind(1, r.pass_id).bind(2, r.start_tai_ns).bind(3, r.stop_tai_ns).bind(4, r.start_utc);
    s.bind(5, r.stop_utc).bind(6, r.station).bind(7, r.product_path).bind(8, r.raw_path);
    s.bind(9, r.bytes).bind(10, r.frames).bind(11, r.packets).bind(12, r.status);
    s.run(where + ": pass '" + r.pass_id + "'");
  }
  void write_experiments(const PassRecord& r, const std::vector<Experiment>& experiments) const {
    Statement e(db,
                "INSERT INTO experiments (pass_id, experiment_index, experiment_id, kind, "
                "kind_name, start_tai_ns, stop_tai_ns, start_utc, stop_utc, start_sclk_ticks, "
                "stop_sclk_ticks, start_lost, stop_lost, start_bound, stop_bound, command_count) "
                "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16)",
                where);
    Statement c(db,
                "INSERT INTO experiment_commands (pass_id, experiment_index, command_index, "
                "experiment_id, event_type, event_name, time_tai_ns, time_utc, sclk_ticks, "
                "event_row, fields) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)",
                where);
    const std::string what = where + ": pass '" + r.pass_id + "' experiments";
    for (std::size_t i = 0; i < experiments.size(); ++i) {
      const auto& x = experiments[i];
      const auto index = static_cast<std::int64_t>(i);
      e.bind(1, r.pass_id).bind(2, index).bind(3, std::int64_t{x.experiment_id});
      e.bind(4, std::int64_t{x.kind}).bind(5, std::string(experiment_kind_name(x.kind)));
      e.bind(6, x.start_tai_ns).bind(7, x.stop_tai_ns);
      e.bind(8, tai_ns_to_utc_iso(x.start_tai_ns, r.tai_minus_utc_s));
      e.bind(9, tai_ns_to_utc_iso(x.stop_tai_ns, r.tai_minus_utc_s));
      e.bind(10, x.start_sclk_ticks).bind(11, x.stop_sclk_ticks);
      e.bind(12, std::int64_t{x.start_lost}).bind(13, std::int64_t{x.stop_lost});
      e.bind(14, std::string(experiment_bound_name(x.start_bound)));
      e.bind(15, std::string(experiment_bound_name(x.stop_bound)));
      e.bind(16, static_cast<std::uint64_t>(x.commands.size())).run(what);
      for (std::size_t k = 0; k < x.commands.size(); ++k) {
        const auto& cmd = x.commands[k];
        c.bind(1, r.pass_id).bind(2, index).bind(3, static_cast<std::int64_t>(k));
        c.bind(4, std::int64_t{x.experiment_id}).bind(5, std::int64_t{cmd.type});
        c.bind(6, cmd.name).bind(7, cmd.t_tai_ns);
        c.bind(8, tai_ns_to_utc_iso(cmd.t_tai_ns, r.tai_minus_utc_s));
        c.bind(9, cmd.sclk_ticks).bind(10, cmd.event_row).bind(11, cmd.fields_json).run(what);
      }
    }
  }
  bool has_table(const std::string& table) const {
    Statement s(db, "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?1", where);
    s.bind(1, table);
    return s.step(where);
  }
};

Catalogue::Catalogue(const std::filesystem::path& path, CatalogueAccess access)
    : impl_(std::make_unique<Impl>()) {
  // Every throw below leaves impl_ to close the connection (Impl::~Impl).
  impl_->where = "catalogue '" + path.string() + "'";
  const bool read_only = access == CatalogueAccess::kReadOnly;
  const int flags = read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE;
  if (sqlite3_open_v2(path.c_str(), &impl_->db, flags, nullptr) != SQLITE_OK) {
    const std::string msg = impl_->db ? sqlite3_errmsg(impl_->db) : "out of memory";
    throw CatalogueError("cannot open " + impl_->where + ": " + msg);
  }
  sqlite3_busy_timeout(impl_->db, 5000);  // another process may be writing a pass
  // The first statement that reads the file: a file that is no database fails here, named.
  const int version = schema_version();
  impl_->exec("PRAGMA foreign_keys = ON");
  if (version > kCatalogueSchemaVersion)
    throw CatalogueError(impl_->where + ": schema version " + std::to_string(version) +
                         " is newer than this software's " +
                         std::to_string(kCatalogueSchemaVersion));
  if (read_only) return;
  impl_->exec("BEGIN IMMEDIATE");
  try {
    impl_->exec(kSchema);
    impl_->exec(("PRAGMA user_version = " + std::to_string(kCatalogueSchemaVersion)).c_str());
    impl_->exec("COMMIT");
  } catch (...) {
    sqlite3_exec(impl_->db, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

Catalogue::~Catalogue() = default;

int Catalogue::schema_version() const {
  Statement s(impl_->db, "PRAGMA user_version", impl_->where);
  return s.step(impl_->where) ? static_cast<int>(s.i64(0)) : 0;
}

void Catalogue::upsert_pass(PassRecord record) {
  impl_->exec("BEGIN IMMEDIATE");
  try {
    impl_->write_pass(record);
    impl_->exec("COMMIT");
  } catch (...) {
    sqlite3_exec(impl_->db, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

void Catalogue::record_pass(PassRecord record, const ProductSummary& product) {
  auto& m = *impl_;
  m.exec("BEGIN IMMEDIATE");
  try {
    m.write_pass(record);
    for (const char* table :
         {"apids_seen", "losses", "statistics", "experiment_commands", "experiments"}) {
      const std::string sql = std::string("DELETE FROM ") + table + " WHERE pass_id = ?1";
      Statement d(m.db, sql.c_str(), m.where);
      d.bind(1, record.pass_id).run(m.where);
    }
    Statement a(m.db,
                "INSERT INTO apids_seen (pass_id, apid, stream, packets, samples, first_tai_ns, "
                "last_tai_ns) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                m.where);
    for (const auto& s : product.streams) {
      a.bind(1, record.pass_id).bind(2, std::int64_t{s.apid}).bind(3, s.name);
      a.bind(4, s.packets).bind(5, s.samples).bind(6, s.first_tai_ns).bind(7, s.last_tai_ns);
      a.run(m.where + ": apids_seen " + s.name);
    }
    Statement l(m.db, "INSERT INTO losses (pass_id, cause, count) VALUES (?1, ?2, ?3)", m.where);
    for (const auto& [cause, count] : product.rejected_by_cause)
      l.bind(1, record.pass_id).bind(2, cause).bind(3, count).run(m.where + ": losses");
    Statement st(m.db, "INSERT INTO statistics (pass_id, name, value) VALUES (?1, ?2, ?3)",
                 m.where);
    for (const auto& [name, value] : product.link_counters)
      st.bind(1, record.pass_id).bind(2, name).bind(3, value).run(m.where + ": statistics");
    st.bind(1, record.pass_id).bind(2, std::string("images")).bind(3, product.images);
    st.run(m.where + ": statistics");
    st.bind(1, record.pass_id).bind(2, std::string("rejections_logged"));
    st.bind(3, product.rejections_logged).run(m.where + ": statistics");
    m.write_experiments(record, product.experiments);
    m.exec("COMMIT");
  } catch (...) {
    sqlite3_exec(m.db, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

std::optional<PassRecord> Catalogue::find_pass(const std::string& pass_id) const {
  const std::string sql = std::string("SELECT ") + kPassColumns + " FROM passes WHERE id = ?1";
  Statement s(impl_->db, sql.c_str(), impl_->where);
  s.bind(1, pass_id);
  if (!s.step(impl_->where)) return std::nullopt;
  return pass_from_row(s);
}

std::vector<PassRecord> Catalogue::passes() const {
  const std::string sql =
      std::string("SELECT ") + kPassColumns + " FROM passes ORDER BY start_tai_ns, id";
  Statement s(impl_->db, sql.c_str(), impl_->where);
  std::vector<PassRecord> out;
  while (s.step(impl_->where)) out.push_back(pass_from_row(s));
  return out;
}

std::vector<ApidRow> Catalogue::apids_seen(const std::string& pass_id) const {
  Statement s(impl_->db,
              "SELECT pass_id, apid, stream, packets, samples, first_tai_ns, last_tai_ns "
              "FROM apids_seen WHERE pass_id = ?1 ORDER BY apid, stream",
              impl_->where);
  s.bind(1, pass_id);
  std::vector<ApidRow> out;
  while (s.step(impl_->where))
    out.push_back({s.text(0), static_cast<std::uint16_t>(s.i64(1)), s.text(2),
                   static_cast<std::uint64_t>(s.i64(3)), static_cast<std::uint64_t>(s.i64(4)),
                   s.i64(5), s.i64(6)});
  return out;
}

std::vector<LossRow> Catalogue::losses(const std::string& pass_id) const {
  Statement s(impl_->db,
              "SELECT pass_id, cause, count FROM losses WHERE pass_id = ?1 ORDER BY cause",
              impl_->where);
  s.bind(1, pass_id);
  std::vector<LossRow> out;
  while (s.step(impl_->where))
    out.push_back({s.text(0), s.text(1), static_cast<std::uint64_t>(s.i64(2))});
  return out;
}

std::optional<std::uint64_t> Catalogue::statistic(const std::string& pass_id,
                                                  const std::string& name) const {
  Statement s(impl_->db, "SELECT value FROM statistics WHERE pass_id = ?1 AND name = ?2",
              impl_->where);
  s.bind(1, pass_id).bind(2, name);
  if (!s.step(impl_->where)) return std::nullopt;
  return static_cast<std::uint64_t>(s.i64(0));
}

std::vector<Experiment> Catalogue::experiments(const std::string& pass_id) const {
  const auto& m = *impl_;
  if (!m.has_table("experiments") || !m.has_table("experiment_commands"))
    throw CatalogueError(m.where + ": no experiments table (schema version " +
                         std::to_string(schema_version()) +
                         ", written before experiments were recorded): record the pass again");
  Statement s(m.db,
              "SELECT experiment_index, experiment_id, kind, start_tai_ns, stop_tai_ns, "
              "start_sclk_ticks, stop_sclk_ticks, start_lost, stop_lost, start_bound, stop_bound "
              "FROM experiments WHERE pass_id = ?1 ORDER BY experiment_index",
              m.where);
  s.bind(1, pass_id);
  std::vector<Experiment> out;
  std::map<std::int64_t, std::size_t> by_index;
  while (s.step(m.where)) {
    Experiment e;
    e.experiment_id = static_cast<std::uint16_t>(s.i64(1));
    e.kind = static_cast<std::uint8_t>(s.i64(2));
    e.start_tai_ns = s.i64(3);
    e.stop_tai_ns = s.i64(4);
    e.start_sclk_ticks = static_cast<std::uint64_t>(s.i64(5));
    e.stop_sclk_ticks = static_cast<std::uint64_t>(s.i64(6));
    e.start_lost = s.i64(7) != 0;
    e.stop_lost = s.i64(8) != 0;
    try {
      e.start_bound = experiment_bound_from_name(s.text(9));
      e.stop_bound = experiment_bound_from_name(s.text(10));
    } catch (const std::invalid_argument& err) {
      throw CatalogueError(m.where + ": pass '" + pass_id + "': " + err.what());
    }
    by_index[s.i64(0)] = out.size();
    out.push_back(std::move(e));
  }
  Statement c(m.db,
              "SELECT experiment_index, event_type, event_name, time_tai_ns, sclk_ticks, "
              "event_row, fields FROM experiment_commands WHERE pass_id = ?1 "
              "ORDER BY experiment_index, command_index",
              m.where);
  c.bind(1, pass_id);
  while (c.step(m.where)) {
    const auto it = by_index.find(c.i64(0));
    if (it == by_index.end()) continue;  // the foreign key makes this impossible
    out[it->second].commands.push_back({c.text(2), static_cast<std::uint8_t>(c.i64(1)), c.i64(3),
                                        static_cast<std::uint64_t>(c.i64(4)),
                                        static_cast<std::uint64_t>(c.i64(5)), c.text(6)});
  }
  return out;
}

void Catalogue::record_anomalies(const std::string& pass_id, const std::vector<Anomaly>& anomalies,
                                 std::int64_t tai_minus_utc_s) {
  auto& m = *impl_;
  m.exec("BEGIN IMMEDIATE");
  try {
    {
      Statement p(m.db, "SELECT 1 FROM passes WHERE id = ?1", m.where);
      p.bind(1, pass_id);
      if (!p.step(m.where))
        throw CatalogueError(m.where + ": pass '" + pass_id +
                             "' is not recorded (ingest it with --catalogue first)");
    }
    // A second check of the pass replaces its rows; an acknowledgement survives for an anomaly
    // raised again (same rule, stream, field and start).
    std::map<std::string, std::pair<std::string, std::string>> acks;
    const auto key = [](const std::string& rule, const std::string& stream,
                        const std::string& field, std::int64_t start) {
      return rule + "\x1f" + stream + "\x1f" + field + "\x1f" + std::to_string(start);
    };
    {
      Statement a(m.db,
                  "SELECT rule, stream, field, start_tai_ns, acknowledged_by, acknowledged_utc "
                  "FROM anomalies WHERE pass_id = ?1 AND acknowledged = 1",
                  m.where);
      a.bind(1, pass_id);
      while (a.step(m.where))
        acks[key(a.text(0), a.text(1), a.text(2), a.i64(3))] = {a.text(4), a.text(5)};
    }
    Statement d(m.db, "DELETE FROM anomalies WHERE pass_id = ?1", m.where);
    d.bind(1, pass_id).run(m.where);
    Statement ins(m.db,
                  "INSERT INTO anomalies (id, pass_id, rule, kind, severity, stream, field, "
                  "start_tai_ns, stop_tai_ns, start_utc, stop_utc, samples, value, limit_value, "
                  "unit, message, acknowledged, acknowledged_by, acknowledged_utc) VALUES (?1, ?2, "
                  "?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19)",
                  m.where);
    const std::string what = m.where + ": pass '" + pass_id + "' anomalies";
    for (const auto& x : anomalies) {
      const auto ack = acks.find(key(x.rule, x.stream, x.field, x.start_tai_ns));
      ins.bind(1, x.id).bind(2, pass_id).bind(3, x.rule).bind(4, x.kind).bind(5, x.severity);
      ins.bind(6, x.stream).bind(7, x.field).bind(8, x.start_tai_ns).bind(9, x.stop_tai_ns);
      ins.bind(10, tai_ns_to_utc_iso(x.start_tai_ns, tai_minus_utc_s));
      ins.bind(11, tai_ns_to_utc_iso(x.stop_tai_ns, tai_minus_utc_s));
      ins.bind(12, x.samples).bind(13, x.value).bind(14, x.limit).bind(15, x.unit);
      ins.bind(16, x.message).bind(17, std::int64_t{ack != acks.end() ? 1 : 0});
      ins.bind(18, ack != acks.end() ? ack->second.first : std::string());
      ins.bind(19, ack != acks.end() ? ack->second.second : std::string()).run(what);
    }
    m.exec("COMMIT");
  } catch (...) {
    sqlite3_exec(m.db, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

std::vector<AnomalyRecord> Catalogue::anomalies(const std::string& pass_id) const {
  const auto& m = *impl_;
  if (!m.has_table("anomalies"))
    throw CatalogueError(m.where + ": no anomalies table (schema version " +
                         std::to_string(schema_version()) +
                         "): open it for writing once, or run 'aosat check --catalogue' on it");
  const std::string sql =
      std::string(
          "SELECT id, pass_id, rule, kind, severity, stream, field, start_tai_ns, "
          "stop_tai_ns, samples, value, limit_value, unit, message, acknowledged, "
          "acknowledged_by, acknowledged_utc, start_utc FROM anomalies ") +
      (pass_id.empty() ? "" : "WHERE pass_id = ?1 ") + "ORDER BY pass_id, start_tai_ns, id";
  Statement s(m.db, sql.c_str(), m.where);
  if (!pass_id.empty()) s.bind(1, pass_id);
  std::vector<AnomalyRecord> out;
  while (s.step(m.where)) {
    AnomalyRecord r;
    r.anomaly.id = s.text(0);
    r.pass_id = s.text(1);
    r.anomaly.rule = s.text(2);
    r.anomaly.kind = s.text(3);
    r.anomaly.severity = s.text(4);
    r.anomaly.stream = s.text(5);
    r.anomaly.field = s.text(6);
    r.anomaly.start_tai_ns = s.i64(7);
    r.anomaly.stop_tai_ns = s.i64(8);
    r.anomaly.samples = static_cast<std::uint64_t>(s.i64(9));
    r.anomaly.value = s.f64(10);
    r.anomaly.limit = s.f64(11);
    r.anomaly.unit = s.text(12);
    r.anomaly.message = s.text(13);
    r.acknowledged = s.i64(14) != 0;
    r.acknowledged_by = s.text(15);
    r.acknowledged_utc = s.text(16);
    r.start_utc = s.text(17);
    out.push_back(std::move(r));
  }
  return out;
}

bool Catalogue::acknowledge_anomaly(const std::string& id, const std::string& by,
                                    const std::string& utc) {
  auto& m = *impl_;
  if (!m.has_table("anomalies")) return false;
  Statement s(m.db,
              "UPDATE anomalies SET acknowledged = 1, acknowledged_by = ?2, acknowledged_utc = ?3 "
              "WHERE id = ?1",
              m.where);
  s.bind(1, id).bind(2, by).bind(3, utc).run(m.where + ": acknowledge '" + id + "'");
  return sqlite3_changes(m.db) > 0;
}

}  // namespace aosat::products
