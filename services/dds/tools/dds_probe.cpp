// aosat-dds-probe: a minimal participant for checks of a deployment (security, networks): it
// publishes or counts samples on one or more topics with the [dds] settings of a daemon config.
//   aosat-dds-probe CONFIG.toml pub TOPIC[,TOPIC...] COUNT [MATCH_TIMEOUT_S]
//   aosat-dds-probe CONFIG.toml sub TOPIC[,TOPIC...] EXPECT TIMEOUT_S
// Each topic is used with its own IDL type (topics.hpp: the later stages' topics, the rejection
// log, the anomalies, the product and twin statuses); any other name carries PenSample, as the
// telemetry topics do. On the keep-last topics (status, anomaly classes) each sample written is a
// new instance (key = its number), so that all of them are kept there too. pub waits for a matched
// reader on every topic (or the timeout), writes COUNT samples on each, waits for acknowledgements
// and prints "published COUNT matched M" (M: the fewest matched readers of a topic), then one line
// per topic. sub prints "received K" (K: the total) when it has EXPECT samples on every topic or
// the timeout passed, then "TOPIC received K" per topic. A config of "-" means no [dds] table:
// plain participant from CYCLONEDDS_URI, no security. Exit: 0 ok, 1 failure, 2 bad usage.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "aosat/common/toml_config.hpp"
#include "aosat/dds/health.hpp"
#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"

using namespace aosat;
using namespace std::chrono_literals;

namespace {

// One topic of the probe: its writer or reader, behind a type-erased face.
struct Probe {
  virtual ~Probe() = default;
  virtual std::string name() const = 0;
  virtual std::uint32_t matched() const = 0;
  virtual bool write(std::uint64_t i) = 0;  // false: timed out
  virtual void wait_for_acks() = 0;
  virtual std::size_t take() = 0;
};

// Where a sample of T carries its number: the instance key where T is keyed.
template <class T>
void number(T& s, std::uint64_t i);
template <>
void number(aosat_topics_PenSample& s, std::uint64_t i) {
  s.meta.sclk_ticks = i;
  s.force_n = static_cast<float>(i);
}
template <>
void number(aosat_topics_Anomaly& s, std::uint64_t i) {
  dds::copy_bounded(s.id, "probe-" + std::to_string(i));
}
template <>
void number(aosat_topics_AnomalyRun& s, std::uint64_t i) {
  s.pass_id = static_cast<std::uint32_t>(i);
}
template <>
void number(aosat_topics_ProductStatus& s, std::uint64_t i) {
  s.pass_id = static_cast<std::uint32_t>(i);
}
template <>
void number(aosat_topics_TwinRunStatus& s, std::uint64_t i) {
  s.experiment_id = static_cast<std::uint32_t>(i);
}
template <>
void number(aosat_topics_TwinObservable& s, std::uint64_t i) {
  dds::copy_bounded(s.name, "probe");  // class science: few instances (configs/qos.toml), keep-all
  s.t_tai_ns = static_cast<std::int64_t>(i);
}
template <>
void number(aosat_topics_Rejection& s, std::uint64_t i) {
  s.index = i;
  s.context = const_cast<char*>("");  // an unbounded string: never null on the wire
}
template <>
void number(aosat_topics_PassReconstruction& s, std::uint64_t i) {
  s.pass_id = static_cast<std::uint32_t>(i);
  s.product_pass = s.software = s.spin_state = const_cast<char*>("");
}
template <>
void number(aosat_topics_GrainTrack& s, std::uint64_t i) {
  s.diameter_m = static_cast<float>(i);  // one instance, as TwinObservable
}

template <class T>
struct TypedProbe final : Probe {
  std::string topic_name;
  dds::Topic<T> topic;
  std::optional<dds::Writer<T>> writer;
  std::optional<dds::Reader<T>> reader;
  TypedProbe(const dds::Node& node, const std::string& name, bool pub)
      : topic_name(name), topic(node.topic<T>(name)) {
    if (pub)
      writer.emplace(node.writer(topic));
    else
      reader.emplace(node.reader(topic));
  }
  std::string name() const override { return topic_name; }
  std::uint32_t matched() const override { return writer ? writer->matched_readers() : 0; }
  bool write(std::uint64_t i) override {
    T s{};
    number(s, i);
    return writer->write(s) == dds::WriteResult::kOk;
  }
  void wait_for_acks() override { writer->wait_for_acks(2s); }
  std::size_t take() override {
    return reader->take_each([](const auto&, const auto&) {}, 100000);
  }
};

std::unique_ptr<Probe> make_probe(const dds::Node& node, const std::string& name, bool pub) {
  namespace t = dds::topic;
  if (name == t::kAnomaly)
    return std::make_unique<TypedProbe<aosat_topics_Anomaly>>(node, name, pub);
  if (name == t::kAnomalyRun)
    return std::make_unique<TypedProbe<aosat_topics_AnomalyRun>>(node, name, pub);
  if (name == t::kProductStatus)
    return std::make_unique<TypedProbe<aosat_topics_ProductStatus>>(node, name, pub);
  if (name == t::kTwinRunStatus)
    return std::make_unique<TypedProbe<aosat_topics_TwinRunStatus>>(node, name, pub);
  if (name == t::kTwinObservable)
    return std::make_unique<TypedProbe<aosat_topics_TwinObservable>>(node, name, pub);
  if (name == t::kRejection)
    return std::make_unique<TypedProbe<aosat_topics_Rejection>>(node, name, pub);
  if (name == t::kPassReconstruction)
    return std::make_unique<TypedProbe<aosat_topics_PassReconstruction>>(node, name, pub);
  if (name == t::kGrainTrack)
    return std::make_unique<TypedProbe<aosat_topics_GrainTrack>>(node, name, pub);
  return std::make_unique<TypedProbe<aosat_topics_PenSample>>(node, name, pub);
}

std::vector<std::string> split_topics(const std::string& list) {
  std::vector<std::string> out;
  for (std::size_t p = 0; p <= list.size();) {
    const std::size_t comma = std::min(list.find(',', p), list.size());
    if (comma > p) out.push_back(list.substr(p, comma - p));
    p = comma + 1;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr,
                 "usage: aosat-dds-probe CONFIG.toml pub TOPIC[,TOPIC...] COUNT [MATCH_TIMEOUT_S]\n"
                 "       aosat-dds-probe CONFIG.toml sub TOPIC[,TOPIC...] EXPECT TIMEOUT_S\n");
    return 2;
  }
  const std::string config_file = argv[1], mode = argv[2];
  const std::vector<std::string> topic_names = split_topics(argv[3]);
  if (mode != "pub" && !(mode == "sub" && argc > 5)) {
    std::fprintf(stderr, "aosat-dds-probe: unknown mode '%s' (pub or sub)\n", mode.c_str());
    return 2;
  }
  try {
    dds::NodeConfig nc;
    if (config_file != "-") {
      const toml::table root = config::parse_file(config_file);
      const config::Table t(root, config_file);
      nc = dds::NodeConfig::from_table(t.sub("dds"),
                                       std::filesystem::absolute(config_file).parent_path());
    }
    dds::Node node(nc);
    std::vector<std::unique_ptr<Probe>> probes;
    for (const auto& n : topic_names) probes.push_back(make_probe(node, n, mode == "pub"));
    if (mode == "pub") {
      const long count = std::stol(argv[4]);
      const double match_s = argc > 5 ? std::stod(argv[5]) : 5.0;
      const auto end = std::chrono::steady_clock::now() +
                       std::chrono::milliseconds(static_cast<long>(match_s * 1000));
      const auto fewest = [&] {
        std::uint32_t m = UINT32_MAX;
        for (const auto& p : probes) m = std::min(m, p->matched());
        return m;
      };
      while (fewest() == 0 && std::chrono::steady_clock::now() < end) {
        std::this_thread::sleep_for(10ms);
      }
      // A writer matches a reader before that reader has matched the writer (discovery runs
      // both ways); with several topics the first ones' samples could reach a reader that drops
      // them still, so let discovery settle.
      std::this_thread::sleep_for(500ms);
      for (auto& p : probes)
        for (long i = 0; i < count; ++i)
          if (!p->write(static_cast<std::uint64_t>(i))) {
            dds::log_line("dds-probe",
                          p->name() + ": write timed out at sample " + std::to_string(i));
            return 1;
          }
      for (auto& p : probes) p->wait_for_acks();
      std::printf("published %ld matched %u\n", count, fewest());
      for (const auto& p : probes)
        std::printf("%s published %ld matched %u\n", p->name().c_str(), count, p->matched());
      return 0;
    }
    const long expect = std::stol(argv[4]);
    const double timeout_s = std::stod(argv[5]);
    std::vector<long> got(probes.size(), 0);
    const auto end = std::chrono::steady_clock::now() +
                     std::chrono::milliseconds(static_cast<long>(timeout_s * 1000));
    const auto all_in = [&] {
      for (long g : got)
        if (g < expect) return false;
      return true;
    };
    while (!all_in() && std::chrono::steady_clock::now() < end) {
      std::this_thread::sleep_for(20ms);
      for (std::size_t i = 0; i < probes.size(); ++i)
        got[i] += static_cast<long>(probes[i]->take());
    }
    long total = 0;
    for (long g : got) total += g;
    std::printf("received %ld\n", total);
    for (std::size_t i = 0; i < probes.size(); ++i)
      std::printf("%s received %ld\n", probes[i]->name().c_str(), got[i]);
    std::fflush(stdout);
    return 0;
  } catch (const std::exception& e) {
    dds::log_line("dds-probe", std::string("error: ") + e.what());
    return 1;
  }
}
