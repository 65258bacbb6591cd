// FileSource and TcpSource: bytes arrive exactly and in order whatever the chunking; errors name
// the file or address.
#include "aosat/ingest/byte_source.hpp"

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>
#include "temp_dir.hpp"

using namespace aosat::ingest;

namespace {
std::vector<std::uint8_t> pattern(std::size_t n) {
  std::vector<std::uint8_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint8_t>((i * 7919) >> 3);
  return v;
}

std::vector<std::uint8_t> drain(ByteSource& s, std::size_t chunk) {
  std::vector<std::uint8_t> out, buf(chunk);
  for (std::size_t n; (n = s.read(buf)) > 0;) out.insert(out.end(), buf.begin(), buf.begin() + n);
  return out;
}
}  // namespace

TEST_CASE("FileSource reads a file exactly, in any chunk size", "[byte_source]") {
  const auto path = aosat::testing::process_temp_root() /
                    ("aosat-bytesource-" + std::to_string(::getpid()) + ".cadu");
  const auto data = pattern(100'003);
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(data.data()), data.size());
  for (std::size_t chunk : {1u, 1279u, 65536u}) {
    FileSource f(path.string());
    CHECK(f.size_bytes() == data.size());
    CHECK(drain(f, chunk) == data);
  }
  std::filesystem::remove(path);
}

TEST_CASE("FileSource errors name the file and the reason", "[byte_source]") {
  CHECK_THROWS_WITH(FileSource("/nonexistent/x.cadu"),
                    "cannot open '/nonexistent/x.cadu': No such file or directory");
  CHECK_THROWS_WITH(FileSource("/tmp"), Catch::Contains("'/tmp'") && Catch::Contains("directory"));
}

TEST_CASE("tcp:// addresses parse strictly", "[byte_source]") {
  std::string host;
  std::uint16_t port = 0;
  CHECK(parse_tcp_address("tcp://127.0.0.1:5000", host, port));
  CHECK(host == "127.0.0.1");
  CHECK(port == 5000);
  CHECK_FALSE(parse_tcp_address("pass.cadu", host, port));
  CHECK_THROWS_WITH(parse_tcp_address("tcp://host", host, port),
                    Catch::Contains("tcp://HOST:PORT"));
  CHECK_THROWS_WITH(parse_tcp_address("tcp://host:99999", host, port), Catch::Contains("99999"));
  CHECK_THROWS_WITH(parse_tcp_address("tcp://host:12ab", host, port), Catch::Contains("12ab"));
}

TEST_CASE("TcpSource receives a server's bytes exactly until it closes", "[byte_source]") {
  const int lfd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::bind(lfd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
  REQUIRE(::listen(lfd, 1) == 0);
  socklen_t len = sizeof addr;
  ::getsockname(lfd, reinterpret_cast<sockaddr*>(&addr), &len);
  const auto port = ntohs(addr.sin_port);
  const auto data = pattern(300'000);
  std::thread server([&] {
    const int c = ::accept(lfd, nullptr, nullptr);
    for (std::size_t off = 0; off < data.size(); off += 4000)
      ::send(c, data.data() + off, std::min<std::size_t>(4000, data.size() - off), 0);
    ::close(c);
  });
  auto src = open_byte_source("tcp://127.0.0.1:" + std::to_string(port));
  CHECK(src->describe() == "tcp://127.0.0.1:" + std::to_string(port));
  CHECK(drain(*src, 1279) == data);
  server.join();
  ::close(lfd);
}

TEST_CASE("TcpSource names the address it cannot reach", "[byte_source]") {
  // Port 1 on loopback: nothing listens there in a test environment.
  CHECK_THROWS_WITH(TcpSource("127.0.0.1", 1, std::chrono::milliseconds(200)),
                    Catch::Contains("cannot connect to tcp://127.0.0.1:1"));
}
