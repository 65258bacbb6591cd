// dds_test_station: a ground-station front end for the multi-process DDS tests. It runs an
// emulated pass (emulator::PassEmulator) and serves its CADU stream on 127.0.0.1 (ICD 1: the
// front end delivers a byte stream over TCP) at K times the link rate. When the client goes away
// mid-pass (the ingest daemon was killed) it waits for the next client and goes on from the first
// byte the kernel did not accept, so what is lost is exactly what sat in the dead connection.
// At the end it writes the ground truth as JSON: every sample's (stream, apid, vc, seq, sclk),
// every image's (camera, image_no, sclk), every packet's (apid, vc, seq).
//   dds_test_station PORT_FILE TRUTH_JSON RATE_X DURATION_S [DROP_PROBABILITY]
// DROP_PROBABILITY (optional): each CADU is lost on the link with it (FaultConfig, seed 3), so
// the pass has frame gaps, rejected packets and incomplete images.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "aosat/emulator/pass_emulator.hpp"

namespace {
int accept_client(int listen_fd) {
  for (;;) {
    const int fd = ::accept(listen_fd, nullptr, nullptr);
    if (fd >= 0) return fd;
    if (errno != EINTR) return -1;
  }
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 5 && argc != 6) {
    std::fprintf(stderr,
                 "usage: dds_test_station PORT_FILE TRUTH_JSON RATE_X DURATION_S "
                 "[DROP_PROBABILITY]\n");
    return 2;
  }
  std::signal(SIGPIPE, SIG_IGN);
  const double rate_x = std::stod(argv[3]);
  aosat::emulator::PassConfig pc;
  pc.duration_s = std::stod(argv[4]);
  pc.recorded_s = pc.duration_s;
  pc.playback_age_s = pc.duration_s + 30.0;
  pc.spin_cmd_at_s = pc.duration_s / 3.0;
  if (argc == 6) {
    aosat::emulator::FaultConfig faults;
    faults.seed = 3;
    faults.drop_probability = std::stod(argv[5]);
    pc.faults = faults;
  }
  aosat::emulator::PassEmulator emu(pc);

  const int lfd = ::socket(AF_INET, SOCK_STREAM, 0);
  int one = 1;
  ::setsockopt(lfd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  if (::bind(lfd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 || ::listen(lfd, 4) != 0) {
    std::perror("dds_test_station: bind/listen");
    return 1;
  }
  socklen_t len = sizeof addr;
  ::getsockname(lfd, reinterpret_cast<sockaddr*>(&addr), &len);
  {
    std::ofstream pf(std::string(argv[1]) + ".tmp");
    pf << ntohs(addr.sin_port) << "\n";
  }
  std::rename((std::string(argv[1]) + ".tmp").c_str(), argv[1]);

  int fd = accept_client(lfd);
  std::fprintf(stderr, "dds_test_station: client connected\n");
  const auto t0 = std::chrono::steady_clock::now();
  const double bytes_per_s = pc.bit_rate_bps / 8.0 * rate_x;
  std::uint64_t sent = 0;
  int reconnects = 0;
  std::vector<std::uint8_t> chunk;
  bool more = true;
  while (more) {
    chunk.clear();
    more = emu.next_chunk(chunk, 1279 * 8);
    std::size_t off = 0;
    while (off < chunk.size()) {
      const auto due =
          t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                   std::chrono::duration<double>(static_cast<double>(sent) / bytes_per_s));
      std::this_thread::sleep_until(due);
      const ssize_t n = ::send(fd, chunk.data() + off, chunk.size() - off, MSG_NOSIGNAL);
      if (n <= 0) {
        std::fprintf(stderr, "dds_test_station: client lost after %llu bytes, waiting\n",
                     static_cast<unsigned long long>(sent));
        ::close(fd);
        fd = accept_client(lfd);
        ++reconnects;
        std::fprintf(stderr, "dds_test_station: client reconnected\n");
        continue;
      }
      off += static_cast<std::size_t>(n);
      sent += static_cast<std::uint64_t>(n);
    }
  }
  ::shutdown(fd, SHUT_WR);
  ::close(fd);
  ::close(lfd);

  const auto& truth = emu.truth();
  nlohmann::json j;
  j["bytes"] = sent;
  j["reconnects"] = reconnects;
  auto& samples = j["samples"] = nlohmann::json::array();
  for (const auto& s : truth.samples) {
    const auto& p = truth.packets.at(s.packet_index);
    samples.push_back({s.stream, s.apid, p.vc, p.sequence_count, s.sclk_ticks});
  }
  auto& images = j["images"] = nlohmann::json::array();
  for (const auto& i : truth.images) images.push_back({i.camera, i.image_no, i.sclk_ticks});
  auto& packets = j["packets"] = nlohmann::json::array();
  for (const auto& p : truth.packets) packets.push_back({p.apid, p.vc, p.sequence_count});
  std::ofstream(argv[2]) << j.dump() << "\n";
  std::fprintf(stderr, "dds_test_station: pass done, %llu bytes, %zu samples, %zu images\n",
               static_cast<unsigned long long>(sent), truth.samples.size(), truth.images.size());
  return 0;
}
