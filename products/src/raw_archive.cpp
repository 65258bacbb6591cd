#include "aosat/products/raw_archive.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

namespace aosat::products {

RawArchive::RawArchive(const std::filesystem::path& path, const RawArchiveMeta& meta,
                       std::chrono::milliseconds sync_interval)
    : path_(path), sync_interval_(sync_interval), last_sync_(std::chrono::steady_clock::now()) {
  write_meta(path, meta);
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw ArchiveError("cannot create raw archive '" + path.string() +
                       "': " + std::strerror(errno));
}

RawArchive::~RawArchive() {
  if (fd_ >= 0) {
    ::fsync(fd_);
    ::close(fd_);
  }
}

void RawArchive::append(std::span<const std::uint8_t> bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw ArchiveError("cannot write raw archive '" + path_.string() +
                         "': " + std::strerror(errno));
    }
    done += static_cast<std::size_t>(n);
  }
  bytes_written_ += bytes.size();
  if (std::chrono::steady_clock::now() - last_sync_ >= sync_interval_) sync();
}

void RawArchive::sync() {
  if (::fsync(fd_) != 0)
    throw ArchiveError("cannot fsync raw archive '" + path_.string() +
                       "': " + std::strerror(errno));
  last_sync_ = std::chrono::steady_clock::now();
}

std::filesystem::path RawArchive::meta_path(const std::filesystem::path& archive) {
  return archive.string() + ".json";
}

void RawArchive::write_meta(const std::filesystem::path& archive, const RawArchiveMeta& meta) {
  const nlohmann::json j = {{"format", "AOSAT+ raw CADU archive"},
                            {"cadu_bytes", 1279},
                            {"t_start_tai_ns", meta.t_start_tai_ns},
                            {"bit_rate_bps", meta.bit_rate_bps},
                            {"station", meta.station},
                            {"pass_id", meta.pass_id},
                            {"source", meta.source}};
  const auto target = meta_path(archive);
  const auto tmp = std::filesystem::path(target.string() + ".tmp");
  {
    std::ofstream out(tmp);
    if (!out) throw ArchiveError("cannot write '" + tmp.string() + "': " + std::strerror(errno));
    out << j.dump(2) << "\n";
    if (!out.flush()) throw ArchiveError("cannot write '" + tmp.string() + "'");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, target, ec);  // atomic: a reader sees the old or the new sidecar
  if (ec) throw ArchiveError("cannot write '" + target.string() + "': " + ec.message());
}

std::optional<RawArchiveMeta> RawArchive::read_meta(const std::filesystem::path& archive) {
  const auto p = meta_path(archive);
  std::ifstream in(p);
  if (!in) return std::nullopt;
  try {
    const auto j = nlohmann::json::parse(in);
    RawArchiveMeta m;
    m.t_start_tai_ns = j.at("t_start_tai_ns").get<std::int64_t>();
    m.bit_rate_bps = j.at("bit_rate_bps").get<double>();
    m.station = j.value("station", "");
    m.pass_id = j.value("pass_id", "");
    m.source = j.value("source", "");
    if (!(m.bit_rate_bps > 0)) throw ArchiveError("bit_rate_bps must be > 0");
    return m;
  } catch (const std::exception& e) {
    throw ArchiveError("bad raw archive sidecar '" + p.string() + "': " + e.what());
  }
}

}  // namespace aosat::products
