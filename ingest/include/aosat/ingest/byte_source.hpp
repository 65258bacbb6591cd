// Byte sources feeding the receive chain: the ground-station front end delivers a continuous
// CADU byte stream over TCP or recorded to a file (../shared/ICD.md section 1). A source only
// moves bytes; it knows nothing of CADUs, so chunk boundaries are arbitrary.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>

namespace aosat::ingest {

// An I/O failure; the message names the file or address and the system error, e.g.
// "cannot open 'x.cadu': No such file or directory".
class SourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ByteSource {
 public:
  virtual ~ByteSource() = default;
  // Reads up to buffer.size() bytes; blocks until at least one byte or end of stream.
  // Returns 0 only at end of stream. Throws SourceError on I/O errors.
  virtual std::size_t read(std::span<std::uint8_t> buffer) = 0;
  // "file 'x.cadu'" or "tcp://127.0.0.1:5000": used in messages.
  virtual std::string describe() const = 0;
};

// A regular file or a FIFO, read sequentially.
class FileSource final : public ByteSource {
 public:
  explicit FileSource(const std::string& path);  // throws SourceError naming the path
  ~FileSource() override;
  FileSource(const FileSource&) = delete;
  FileSource& operator=(const FileSource&) = delete;
  std::size_t read(std::span<std::uint8_t> buffer) override;
  std::string describe() const override { return "'" + path_ + "'"; }
  // Size in bytes for regular files (for progress), 0 for FIFOs and others.
  std::uint64_t size_bytes() const { return size_bytes_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::uint64_t size_bytes_ = 0;
};

// TCP client: connects to host:port, retrying until connect_timeout (the front end may come up
// a moment after us). End of stream is the peer closing the connection.
class TcpSource final : public ByteSource {
 public:
  TcpSource(const std::string& host, std::uint16_t port,
            std::chrono::milliseconds connect_timeout = std::chrono::seconds(10));
  ~TcpSource() override;
  TcpSource(const TcpSource&) = delete;
  TcpSource& operator=(const TcpSource&) = delete;
  std::size_t read(std::span<std::uint8_t> buffer) override;
  std::string describe() const override;

 private:
  std::string host_;
  std::uint16_t port_;
  int fd_ = -1;
};

// "tcp://HOST:PORT" -> TcpSource, anything else -> FileSource. Throws SourceError on a malformed
// address or an unreachable source.
std::unique_ptr<ByteSource> open_byte_source(
    const std::string& spec, std::chrono::milliseconds connect_timeout = std::chrono::seconds(10));

// Parses "tcp://HOST:PORT"; returns false if spec does not start with "tcp://".
// Throws SourceError if it does but HOST or PORT is malformed.
bool parse_tcp_address(const std::string& spec, std::string& host, std::uint16_t& port);

}  // namespace aosat::ingest
