// aosat-dds-bench: image-topic throughput and round-trip latency through aosat_dds (the C++
// layer over Cyclone's C API), run by bench/run_dds_bench.sh next to Cyclone's own ddsperf.
//   aosat-dds-bench pub SIZE_BYTES SECONDS     publish aosat_topics_Image samples flat out
//   aosat-dds-bench sub SECONDS                print "throughput MBPS samples N lost L"
//   aosat-dds-bench pong SECONDS               echo pings back
//   aosat-dds-bench ping SIZE_BYTES COUNT      print "latency_us median M p90 P min X"
// QoS: the "image" class of configs/qos.toml (reliable, keep-all) with volatile durability, as
// ddsperf's data topic: a transient-local writer would keep every benchmark sample for late
// joiners, which measures memory, not the transport. Domain: CYCLONEDDS_URI (the script sets the
// loopback config and a private domain id through AOSAT_BENCH_DOMAIN).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"

using namespace aosat::dds;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

Qos bench_qos(const Node& node) {
  Qos q = node.qos().by_name("image").writer_qos();
  q.volatile_durability();
  q.resource_limits(DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  return q;
}

// Ping/pong as ddsperf's: reliable keep-last 1 (ddsperf -h: "ping/pong is always keep-last-1").
Qos ping_qos(const Node& node) {
  Qos q = bench_qos(node);
  q.keep_last(1);
  return q;
}

NodeConfig config_from_env() {
  NodeConfig c;
  if (const char* d = std::getenv("AOSAT_BENCH_DOMAIN")) c.domain_id = std::stoul(d);
  if (const char* f = std::getenv("AOSAT_BENCH_CYCLONE")) c.cyclone_config = f;
  return c;
}

template <class W>
void wait_match(const W& w, std::chrono::seconds timeout) {
  const auto end = Clock::now() + timeout;
  while (w.matched_readers() == 0 && Clock::now() < end) std::this_thread::sleep_for(5ms);
}

int pub(std::size_t size, double seconds) {
  Node node(config_from_env());
  auto topic = node.topic<aosat_topics_Image>(topic::kImage);
  const Qos q = bench_qos(node);
  Writer<aosat_topics_Image> w(node.participant(), topic, &q);
  wait_match(w, 10s);
  std::vector<std::uint8_t> bytes(size, 0x5A);
  aosat_topics_Image img{};
  img.width = 640;
  img.height = static_cast<std::uint16_t>(size / 640);
  img.bytes._buffer = bytes.data();
  img.bytes._length = img.bytes._maximum = static_cast<std::uint32_t>(size);
  const auto end = Clock::now() + std::chrono::milliseconds(static_cast<long>(seconds * 1000));
  std::uint64_t n = 0;
  while (Clock::now() < end) {
    img.image_no = static_cast<std::uint32_t>(n);
    img.meta.sclk_ticks = n;
    if (w.write(img) == WriteResult::kOk) ++n;
  }
  std::printf("published %llu\n", static_cast<unsigned long long>(n));
  return 0;
}

int sub(double seconds) {
  Node node(config_from_env());
  auto topic = node.topic<aosat_topics_Image>(topic::kImage);
  const Qos q = bench_qos(node);
  Reader<aosat_topics_Image> r(node.participant(), topic, &q);
  WaitSet ws(node.participant());
  ws.attach_data(r, 1);
  // Measure from the first sample on, over a window that excludes start-up and shutdown.
  std::uint64_t n = 0, bytes = 0, first_no = 0, last_no = 0;
  Clock::time_point t0{}, t1{};
  const auto end = Clock::now() + std::chrono::milliseconds(static_cast<long>(seconds * 1000));
  while (Clock::now() < end) {
    ws.wait(100ms);
    r.take_each(
        [&](const aosat_topics_Image& s, const dds_sample_info_t&) {
          if (n == 0) {
            t0 = Clock::now();
            first_no = s.image_no;
          } else {
            bytes += s.bytes._length;
          }
          last_no = s.image_no;
          ++n;
          t1 = Clock::now();
        },
        1024);
  }
  const double dt = std::chrono::duration<double>(t1 - t0).count();
  const std::uint64_t expected = n ? last_no - first_no + 1 : 0;
  std::printf("throughput %.1f MBps samples %llu lost %llu\n", dt > 0 ? bytes / dt / 1e6 : 0.0,
              static_cast<unsigned long long>(n),
              static_cast<unsigned long long>(expected - std::min(expected, n)));
  return 0;
}

int pong(double seconds) {
  Node node(config_from_env());
  auto ping_t = node.topic<aosat_topics_Image>("aosat_bench_PING");
  auto pong_t = node.topic<aosat_topics_Image>("aosat_bench_PONG");
  const Qos q = ping_qos(node);
  Reader<aosat_topics_Image> r(node.participant(), ping_t, &q);
  Writer<aosat_topics_Image> w(node.participant(), pong_t, &q);
  WaitSet ws(node.participant());
  ws.attach_data(r, 1);
  const auto end = Clock::now() + std::chrono::milliseconds(static_cast<long>(seconds * 1000));
  while (Clock::now() < end) {
    ws.wait(100ms);
    r.take_each([&](const aosat_topics_Image& s, const dds_sample_info_t&) { w.write(s); });
  }
  return 0;
}

int ping(std::size_t size, long count) {
  Node node(config_from_env());
  auto ping_t = node.topic<aosat_topics_Image>("aosat_bench_PING");
  auto pong_t = node.topic<aosat_topics_Image>("aosat_bench_PONG");
  const Qos q = ping_qos(node);
  Writer<aosat_topics_Image> w(node.participant(), ping_t, &q);
  Reader<aosat_topics_Image> r(node.participant(), pong_t, &q);
  WaitSet ws(node.participant());
  ws.attach_data(r, 1);
  wait_match(w, 10s);
  const auto until = Clock::now() + 10s;
  while (r.matched_writers() == 0 && Clock::now() < until) std::this_thread::sleep_for(5ms);
  std::vector<std::uint8_t> bytes(size, 0x33);
  aosat_topics_Image img{};
  img.bytes._buffer = bytes.data();
  img.bytes._length = img.bytes._maximum = static_cast<std::uint32_t>(size);
  std::vector<double> rtt_us;
  for (long i = 0; i < count; ++i) {
    img.image_no = static_cast<std::uint32_t>(i);
    const auto t0 = Clock::now();
    w.write(img);
    bool got = false;
    while (!got) {
      if (ws.wait(1s).empty()) break;
      r.take_each([&](const aosat_topics_Image& s, const dds_sample_info_t&) {
        got = got || s.image_no == img.image_no;
      });
    }
    if (!got) break;
    if (i >= count / 10) {  // first 10 %: warm-up
      rtt_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    }
  }
  std::sort(rtt_us.begin(), rtt_us.end());
  if (rtt_us.empty()) {
    std::printf("latency_us none\n");
    return 1;
  }
  std::printf("latency_us median %.1f p90 %.1f min %.1f n %zu\n", rtt_us[rtt_us.size() / 2],
              rtt_us[rtt_us.size() * 9 / 10], rtt_us.front(), rtt_us.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "pub" && argc == 4) return pub(std::stoul(argv[2]), std::stod(argv[3]));
  if (mode == "sub" && argc == 3) return sub(std::stod(argv[2]));
  if (mode == "pong" && argc == 3) return pong(std::stod(argv[2]));
  if (mode == "ping" && argc == 4) return ping(std::stoul(argv[2]), std::stol(argv[3]));
  std::fprintf(stderr,
               "usage: aosat-dds-bench pub SIZE SECONDS | sub SECONDS | pong SECONDS | "
               "ping SIZE COUNT\n");
  return 2;
}
