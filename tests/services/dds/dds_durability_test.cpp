// Durability QoS (configs/qos.toml, DDS 1.4 2.2.3.4): a science reader that joins after samples
// were written gets all of them from the transient-local writer; a "live" display reader gets
// only what is written after it joined, and the newest first when it falls behind (keep-last).
// A twin-class writer that unregisters its instances hands a late joiner only what it wrote
// after (aosat-twind keeps one replay, not every replay since it started).
#include <catch2/catch.hpp>

#include <chrono>
#include <thread>

#include "aosat/dds/health.hpp"
#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"
#include "dds_test_util.hpp"

using namespace aosat::dds;
using namespace std::chrono_literals;

namespace {
Node& node() {
  static Node n(test::loopback_config());
  return n;
}
template <class Pred>
bool wait_until(Pred pred, std::chrono::milliseconds timeout = 5000ms) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(2ms);
  }
  return pred();
}
}  // namespace

TEST_CASE("late science reader receives the whole history, live reader only new samples",
          "[dds][durability]") {
  // The writer lives on its own participant, as the ingest daemon would (on the domain node()
  // created from the loopback configuration).
  node();
  Participant pub(test::private_domain_id());
  Topic<aosat_topics_PenSample> pub_topic(pub, topic::kPen);
  const Qos wq = node().qos().for_topic(topic::kPen).writer_qos();
  Writer<aosat_topics_PenSample> writer(pub, pub_topic, &wq);
  constexpr std::uint64_t kEarly = 3000;
  for (std::uint64_t i = 0; i < kEarly; ++i) {
    aosat_topics_PenSample s{};
    s.meta.sclk_ticks = i;
    REQUIRE(writer.write(s) == WriteResult::kOk);
  }

  // Join mid-pass.
  auto topic = node().topic<aosat_topics_PenSample>(topic::kPen);
  auto science = node().reader(topic);
  auto live = node().reader(topic, "live");
  REQUIRE(wait_until([&] { return writer.matched_readers() == 2; }));

  std::vector<std::uint64_t> got;
  REQUIRE(wait_until([&] {
    science.take_each([&](const aosat_topics_PenSample& s,
                          const dds_sample_info_t&) { got.push_back(s.meta.sclk_ticks); },
                      100000);
    return got.size() >= kEarly;
  }));
  REQUIRE(got.size() == kEarly);
  for (std::uint64_t i = 0; i < kEarly; ++i) REQUIRE(got[i] == i);

  std::this_thread::sleep_for(100ms);
  std::size_t live_old = live.take_each([](const auto&, const auto&) {}, 100000);
  CHECK(live_old == 0);  // volatile: nothing from before it joined

  // After joining, 100 more samples; the live reader keeps only the newest 8 (depth 8).
  for (std::uint64_t i = kEarly; i < kEarly + 100; ++i) {
    aosat_topics_PenSample s{};
    s.meta.sclk_ticks = i;
    REQUIRE(writer.write(s) == WriteResult::kOk);
  }
  REQUIRE(writer.wait_for_acks(5s));
  std::vector<std::uint64_t> live_got;
  REQUIRE(wait_until([&] {
    live.take_each([&](const aosat_topics_PenSample& s, const dds_sample_info_t&) {
      live_got.push_back(s.meta.sclk_ticks);
    });
    return !live_got.empty() && live_got.back() == kEarly + 99;
  }));
  CHECK(live_got.size() <= 8);
  got.clear();
  REQUIRE(wait_until([&] {
    science.take_each([&](const aosat_topics_PenSample& s, const dds_sample_info_t&) {
      got.push_back(s.meta.sclk_ticks);
    });
    return got.size() >= 100;
  }));
  CHECK(got.front() == kEarly);
  CHECK(got.back() == kEarly + 99);
}

TEST_CASE("an unregistered instance's history is not handed to a late joiner",
          "[dds][durability]") {
  node();
  Participant pub(test::private_domain_id());
  Topic<aosat_topics_TwinObservable> pub_topic(pub, topic::kTwinObservable);
  const Qos wq = node().qos().for_topic(topic::kTwinObservable).writer_qos();
  Writer<aosat_topics_TwinObservable> writer(pub, pub_topic, &wq);
  const auto write = [&](const char* name, std::uint32_t pass_id, int i) {
    aosat_topics_TwinObservable o{};
    copy_bounded(o.name, std::string(name));
    o.pass_id = pass_id;
    o.t_tai_ns = i;
    REQUIRE(writer.write(o) == WriteResult::kOk);
  };
  // The previous replay: two series of 500 points, then its names unregistered.
  for (int i = 0; i < 500; ++i) {
    write("pen_force_n", 1, i);
    write("bed_height_m", 1, i);
  }
  for (const char* name : {"pen_force_n", "bed_height_m"}) {
    aosat_topics_TwinObservable key{};
    copy_bounded(key.name, std::string(name));
    writer.unregister_instance(key);
  }
  aosat_topics_TwinObservable never_written{};
  copy_bounded(never_written.name, std::string("not_a_series"));
  writer.unregister_instance(never_written);  // not an error
  // The newest replay: one series of 20 points.
  for (int i = 0; i < 20; ++i) write("pen_force_n", 2, i);

  auto topic = node().topic<aosat_topics_TwinObservable>(topic::kTwinObservable);
  auto late = node().reader(topic);
  REQUIRE(wait_until([&] { return writer.matched_readers() == 1; }));
  std::vector<aosat_topics_TwinObservable> got;
  const auto take = [&] {
    late.take_each(
        [&](const aosat_topics_TwinObservable& o, const dds_sample_info_t&) { got.push_back(o); },
        100000);
  };
  REQUIRE(wait_until([&] {
    take();
    return got.size() >= 20;
  }));
  std::this_thread::sleep_for(300ms);  // anything more the writer still had would arrive by now
  take();
  REQUIRE(got.size() == 20);
  for (int i = 0; i < 20; ++i) {
    CHECK(std::string(got[i].name) == "pen_force_n");
    CHECK(got[i].pass_id == 2);
    CHECK(got[i].t_tai_ns == i);
  }
}
