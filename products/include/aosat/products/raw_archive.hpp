// The raw archive: the CADU byte stream exactly as received, appended as it arrives, so a pass
// can be decoded again (`aosat ingest RAW.cadu`). The bytes file holds nothing else (any CCSDS
// tool reads it); a JSON sidecar RAW.cadu.json records what decoding needs to reproduce the
// first decode: the station's TAI time of the first byte and the link bit rate, from which
// Earth reception times are derived (ingest::LinkClock).
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>

namespace aosat::products {

class ArchiveError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RawArchiveMeta {
  std::int64_t t_start_tai_ns = 0;  // TAI of the first byte (ns since 2000-01-01T12:00:00 TAI)
  double bit_rate_bps = 1.0e6;
  std::string station;
  std::string pass_id;
  std::string source;  // where the bytes came from ("tcp://127.0.0.1:5000")
};

class RawArchive {
 public:
  // Creates (truncates) path and writes the sidecar. fsync after every sync_interval of wall
  // time (a SIGKILL loses nothing written; fsync bounds what a power loss can take).
  RawArchive(const std::filesystem::path& path, const RawArchiveMeta& meta,
             std::chrono::milliseconds sync_interval = std::chrono::seconds(1));
  ~RawArchive();
  RawArchive(const RawArchive&) = delete;
  RawArchive& operator=(const RawArchive&) = delete;

  void append(std::span<const std::uint8_t> bytes);  // throws ArchiveError naming the file
  void sync();
  std::uint64_t bytes_written() const { return bytes_written_; }
  const std::filesystem::path& path() const { return path_; }

  static std::filesystem::path meta_path(const std::filesystem::path& archive);
  // The sidecar of an archive, if present; throws ArchiveError if present but unreadable.
  static std::optional<RawArchiveMeta> read_meta(const std::filesystem::path& archive);
  static void write_meta(const std::filesystem::path& archive, const RawArchiveMeta& meta);

 private:
  std::filesystem::path path_;
  int fd_ = -1;
  std::uint64_t bytes_written_ = 0;
  std::chrono::milliseconds sync_interval_;
  std::chrono::steady_clock::time_point last_sync_;
};

}  // namespace aosat::products
