#include "aosat/ingest/byte_source.hpp"

#include <cerrno>
#include <charconv>
#include <cstring>
#include <thread>

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

namespace aosat::ingest {

namespace {
std::string errno_text(int err) {
  return std::strerror(err);
}
}  // namespace

FileSource::FileSource(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw SourceError("cannot open '" + path + "': " + errno_text(errno));
  struct stat st {};
  if (::fstat(fd_, &st) == 0) {
    if (S_ISDIR(st.st_mode)) {
      ::close(fd_);
      fd_ = -1;
      throw SourceError("cannot read '" + path + "': Is a directory");
    }
    if (S_ISREG(st.st_mode)) size_bytes_ = static_cast<std::uint64_t>(st.st_size);
  }
}

FileSource::~FileSource() {
  if (fd_ >= 0) ::close(fd_);
}

std::size_t FileSource::read(std::span<std::uint8_t> buffer) {
  if (buffer.empty()) return 0;
  for (;;) {
    const ssize_t n = ::read(fd_, buffer.data(), buffer.size());
    if (n >= 0) return static_cast<std::size_t>(n);
    if (errno == EINTR) continue;
    throw SourceError("cannot read '" + path_ + "': " + errno_text(errno));
  }
}

bool parse_tcp_address(const std::string& spec, std::string& host, std::uint16_t& port) {
  constexpr std::string_view kScheme = "tcp://";
  if (spec.rfind(kScheme, 0) != 0) return false;
  const std::string rest = spec.substr(kScheme.size());
  const auto colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size())
    throw SourceError("bad address '" + spec + "': expected tcp://HOST:PORT");
  host = rest.substr(0, colon);
  const std::string port_text = rest.substr(colon + 1);
  unsigned value = 0;
  const auto [ptr, ec] =
      std::from_chars(port_text.data(), port_text.data() + port_text.size(), value);
  if (ec != std::errc{} || ptr != port_text.data() + port_text.size() || value == 0 ||
      value > 65535)
    throw SourceError("bad address '" + spec + "': port '" + port_text +
                      "' is not a number in 1..65535");
  port = static_cast<std::uint16_t>(value);
  return true;
}

TcpSource::TcpSource(const std::string& host, std::uint16_t port,
                     std::chrono::milliseconds connect_timeout)
    : host_(host), port_(port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  const std::string port_text = std::to_string(port);
  const int rc = ::getaddrinfo(host.c_str(), port_text.c_str(), &hints, &found);
  if (rc != 0)
    throw SourceError("cannot resolve '" + host + "' (" + describe() + "): " + gai_strerror(rc));

  // Retry refused connections until the deadline: the front end (or emulator) may still be
  // starting its listener.
  const auto deadline = std::chrono::steady_clock::now() + connect_timeout;
  int last_errno = 0;
  for (;;) {
    for (addrinfo* a = found; a != nullptr; a = a->ai_next) {
      const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
      if (fd < 0) {
        last_errno = errno;
        continue;
      }
      if (::connect(fd, a->ai_addr, a->ai_addrlen) == 0) {
        fd_ = fd;
        break;
      }
      last_errno = errno;
      ::close(fd);
    }
    if (fd_ >= 0 || std::chrono::steady_clock::now() >= deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ::freeaddrinfo(found);
  if (fd_ < 0) throw SourceError("cannot connect to " + describe() + ": " + errno_text(last_errno));
}

TcpSource::~TcpSource() {
  if (fd_ >= 0) ::close(fd_);
}

std::string TcpSource::describe() const {
  return "tcp://" + host_ + ":" + std::to_string(port_);
}

std::size_t TcpSource::read(std::span<std::uint8_t> buffer) {
  if (buffer.empty()) return 0;
  for (;;) {
    const ssize_t n = ::recv(fd_, buffer.data(), buffer.size(), 0);
    if (n >= 0) return static_cast<std::size_t>(n);
    if (errno == EINTR) continue;
    throw SourceError("cannot read from " + describe() + ": " + errno_text(errno));
  }
}

std::unique_ptr<ByteSource> open_byte_source(const std::string& spec,
                                             std::chrono::milliseconds connect_timeout) {
  std::string host;
  std::uint16_t port = 0;
  if (parse_tcp_address(spec, host, port))
    return std::make_unique<TcpSource>(host, port, connect_timeout);
  return std::make_unique<FileSource>(spec);
}

}  // namespace aosat::ingest
