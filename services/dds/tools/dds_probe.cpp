// aosat-dds-probe: a minimal participant for checks of a deployment (security, networks): it
// publishes or counts PEN samples on one topic with the [dds] settings of a daemon config.
//   aosat-dds-probe CONFIG.toml pub TOPIC COUNT [MATCH_TIMEOUT_S]
//   aosat-dds-probe CONFIG.toml sub TOPIC EXPECT TIMEOUT_S
// pub waits for a matched reader (or the timeout), writes COUNT samples (sclk 0..COUNT-1), waits
// for acknowledgements and prints "published COUNT matched M". sub prints "received K" when it
// has EXPECT samples or the timeout passed. A config of "-" means no [dds] table: plain
// participant from CYCLONEDDS_URI, no security. Exit: 0 ok, 1 failure, 2 bad usage.
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>
#include <thread>

#include "aosat/common/toml_config.hpp"
#include "aosat/dds/health.hpp"
#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"

using namespace aosat;
using namespace std::chrono_literals;

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr,
                 "usage: aosat-dds-probe CONFIG.toml pub TOPIC COUNT [MATCH_TIMEOUT_S]\n"
                 "       aosat-dds-probe CONFIG.toml sub TOPIC EXPECT TIMEOUT_S\n");
    return 2;
  }
  const std::string config_file = argv[1], mode = argv[2], topic_name = argv[3];
  try {
    dds::NodeConfig nc;
    if (config_file != "-") {
      const toml::table root = config::parse_file(config_file);
      const config::Table t(root, config_file);
      nc = dds::NodeConfig::from_table(t.sub("dds"),
                                       std::filesystem::absolute(config_file).parent_path());
    }
    dds::Node node(nc);
    auto topic = node.topic<aosat_topics_PenSample>(topic_name);
    if (mode == "pub") {
      const long count = std::stol(argv[4]);
      const double match_s = argc > 5 ? std::stod(argv[5]) : 5.0;
      auto writer = node.writer(topic);
      const auto end = std::chrono::steady_clock::now() +
                       std::chrono::milliseconds(static_cast<long>(match_s * 1000));
      while (writer.matched_readers() == 0 && std::chrono::steady_clock::now() < end) {
        std::this_thread::sleep_for(10ms);
      }
      for (long i = 0; i < count; ++i) {
        aosat_topics_PenSample s{};
        s.meta.sclk_ticks = static_cast<std::uint64_t>(i);
        s.force_n = static_cast<float>(i);
        if (writer.write(s) != dds::WriteResult::kOk) {
          dds::log_line("dds-probe", "write timed out at sample " + std::to_string(i));
          return 1;
        }
      }
      writer.wait_for_acks(2s);
      std::printf("published %ld matched %u\n", count, writer.matched_readers());
      return 0;
    }
    if (mode == "sub" && argc > 5) {
      const long expect = std::stol(argv[4]);
      const double timeout_s = std::stod(argv[5]);
      auto reader = node.reader(topic);
      dds::WaitSet ws(node.participant());
      ws.attach_data(reader, 1);
      long got = 0;
      const auto end = std::chrono::steady_clock::now() +
                       std::chrono::milliseconds(static_cast<long>(timeout_s * 1000));
      while (got < expect && std::chrono::steady_clock::now() < end) {
        ws.wait(50ms);
        got += static_cast<long>(reader.take_each([](const auto&, const auto&) {}, 100000));
      }
      std::printf("received %ld\n", got);
      std::fflush(stdout);
      return 0;
    }
    std::fprintf(stderr, "aosat-dds-probe: unknown mode '%s' (pub or sub)\n", mode.c_str());
    return 2;
  } catch (const std::exception& e) {
    dds::log_line("dds-probe", std::string("error: ") + e.what());
    return 1;
  }
}
