// The twin daemon's persistent queue (twin_queue.hpp), one SQLite table.
#include "aosat/products/twin_queue.hpp"

#include <sqlite3.h>

#include <chrono>
#include <ctime>

#include "aosat/products/pass_product.hpp"

namespace aosat::products {
namespace {

constexpr const char* kSchema = R"(
CREATE TABLE IF NOT EXISTS twin_jobs (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  dds_pass_id INTEGER NOT NULL,
  pass_name TEXT NOT NULL DEFAULT '',
  experiment_id INTEGER NOT NULL,
  product_path TEXT NOT NULL DEFAULT '',
  state TEXT NOT NULL DEFAULT 'queued',
  attempts INTEGER NOT NULL DEFAULT 0,
  result TEXT NOT NULL DEFAULT '',
  queued_utc TEXT NOT NULL,
  finished_utc TEXT NOT NULL DEFAULT '',
  UNIQUE (dds_pass_id, experiment_id)
);
UPDATE twin_jobs SET state = 'queued' WHERE state = 'running';)";

std::string utc_now() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}

class Statement {
 public:
  Statement(sqlite3* db, const char* sql, const std::filesystem::path& where)
      : db_(db), where_(where.string()) {
    if (sqlite3_prepare_v2(db, sql, -1, &st_, nullptr) != SQLITE_OK)
      throw ProductError(where_ + ": " + sqlite3_errmsg(db));
  }
  ~Statement() { sqlite3_finalize(st_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  sqlite3_stmt* get() const { return st_; }
  Statement& text(int i, const std::string& v) {
    sqlite3_bind_text(st_, i, v.c_str(), int(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Statement& integer(int i, std::int64_t v) {
    sqlite3_bind_int64(st_, i, v);
    return *this;
  }
  int step() {
    const int rc = sqlite3_step(st_);
    if (rc != SQLITE_ROW && rc != SQLITE_DONE)
      throw ProductError(where_ + ": twin queue: " + sqlite3_errmsg(db_));
    return rc;
  }

 private:
  sqlite3* db_;
  std::string where_;
  sqlite3_stmt* st_ = nullptr;
};

std::string column_text(sqlite3_stmt* st, int i) {
  const auto* p = sqlite3_column_text(st, i);
  return p ? reinterpret_cast<const char*>(p) : "";
}

constexpr const char* kColumns =
    "id, dds_pass_id, pass_name, experiment_id, product_path, state, attempts, result, "
    "queued_utc, finished_utc";

TwinJob row(sqlite3_stmt* st) {
  TwinJob j;
  j.id = sqlite3_column_int64(st, 0);
  j.dds_pass_id = static_cast<std::uint32_t>(sqlite3_column_int64(st, 1));
  j.pass_name = column_text(st, 2);
  j.experiment_id = static_cast<std::uint32_t>(sqlite3_column_int64(st, 3));
  j.product_path = column_text(st, 4);
  j.state = column_text(st, 5);
  j.attempts = static_cast<std::uint32_t>(sqlite3_column_int64(st, 6));
  j.result = column_text(st, 7);
  j.queued_utc = column_text(st, 8);
  j.finished_utc = column_text(st, 9);
  return j;
}

}  // namespace

TwinQueue::TwinQueue(const std::filesystem::path& path) : path_(path) {
  if (!path.parent_path().empty()) {
    std::error_code ec;
    std::filesystem::create_directories(path.parent_path(), ec);
  }
  if (sqlite3_open(path_.c_str(), &db_) != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw ProductError(path_.string() + ": cannot open the twin queue: " + msg);
  }
  sqlite3_busy_timeout(db_, 5000);
  char* err = nullptr;
  if (sqlite3_exec(db_, kSchema, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "?";
    sqlite3_free(err);
    sqlite3_close(db_);
    db_ = nullptr;
    throw ProductError(path_.string() + ": not a twin queue: " + msg);
  }
}

TwinQueue::~TwinQueue() {
  sqlite3_close(db_);
}

bool TwinQueue::enqueue(std::uint32_t dds_pass_id, std::uint32_t experiment_id) {
  Statement st(db_,
               "INSERT OR IGNORE INTO twin_jobs (dds_pass_id, experiment_id, queued_utc) "
               "VALUES (?1, ?2, ?3)",
               path_);
  st.integer(1, dds_pass_id).integer(2, experiment_id).text(3, utc_now());
  st.step();
  return sqlite3_changes(db_) == 1;
}

void TwinQueue::set_product(std::uint32_t dds_pass_id, const std::string& pass_name,
                            const std::string& product_path) {
  Statement st(db_, "UPDATE twin_jobs SET pass_name = ?2, product_path = ?3 WHERE dds_pass_id = ?1",
               path_);
  st.integer(1, dds_pass_id).text(2, pass_name).text(3, product_path);
  st.step();
}

std::optional<TwinJob> TwinQueue::claim() {
  // One statement: the choice and the mark are atomic for SQLite's single writer.
  const std::string sql =
      std::string(
          "UPDATE twin_jobs SET state = 'running', attempts = attempts + 1 WHERE id = ("
          "SELECT id FROM twin_jobs q WHERE q.state = 'queued' AND q.product_path != '' "
          "AND NOT EXISTS (SELECT 1 FROM twin_jobs r WHERE r.state = 'running' AND "
          "r.product_path = q.product_path) ORDER BY q.id LIMIT 1) RETURNING ") +
      kColumns;
  Statement st(db_, sql.c_str(), path_);
  if (st.step() == SQLITE_ROW) {
    TwinJob j = row(st.get());
    while (st.step() == SQLITE_ROW) {
    }
    return j;
  }
  return std::nullopt;
}

void TwinQueue::finish(std::int64_t id, bool ok, const std::string& result) {
  Statement st(db_, "UPDATE twin_jobs SET state = ?2, result = ?3, finished_utc = ?4 WHERE id = ?1",
               path_);
  st.integer(1, id).text(2, ok ? "done" : "failed").text(3, result).text(4, utc_now());
  st.step();
}

std::vector<TwinJob> TwinQueue::read(const std::filesystem::path& path) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    const std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    throw ProductError(path.string() + ": cannot open the twin queue: " + msg);
  }
  sqlite3_busy_timeout(db, 5000);
  std::vector<TwinJob> out;
  try {
    const std::string sql = std::string("SELECT ") + kColumns + " FROM twin_jobs ORDER BY id";
    Statement st(db, sql.c_str(), path);
    while (st.step() == SQLITE_ROW) out.push_back(row(st.get()));
  } catch (...) {
    sqlite3_close(db);
    throw;
  }
  sqlite3_close(db);
  return out;
}

std::vector<TwinJob> TwinQueue::jobs() const {
  const std::string sql = std::string("SELECT ") + kColumns + " FROM twin_jobs ORDER BY id";
  Statement st(db_, sql.c_str(), path_);
  std::vector<TwinJob> out;
  while (st.step() == SQLITE_ROW) out.push_back(row(st.get()));
  return out;
}

}  // namespace aosat::products
