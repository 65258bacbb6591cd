// aosat_dds entity layer (services/dds/src/entity.cpp): typed writes and takes round-trip exactly,
// entities clean up after themselves, errors name the call.
#include <catch2/catch.hpp>

#include <chrono>
#include <cstring>
#include <numeric>
#include <thread>

#include "aosat/dds/entity.hpp"
#include "aosat/dds/health.hpp"
#include "aosat/dds/qos_config.hpp"
#include "aosat/dds/topics.hpp"
#include "dds_test_util.hpp"

using namespace aosat::dds;
using namespace std::chrono_literals;

namespace {

// The single Node of this process (Cyclone allows one explicit domain creation per id).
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

TEST_CASE("HK sample written through Writer<T> is taken back field for field", "[dds]") {
  auto topic = node().topic<aosat_topics_Hk>("test_entity_hk");
  auto reader = node().reader(topic);
  auto writer = node().writer(topic);
  REQUIRE(wait_until([&] { return writer.matched_readers() == 1; }));

  aosat_topics_Hk hk{};
  hk.meta.pass_id = 7;
  hk.meta.sclk_ticks = (1234ull << 16) | 0x8000;
  hk.meta.t_tai_ns = 851'000'000'000'000'000;
  hk.meta.apid = 0x010;
  hk.meta.sequence_count = 16383;
  hk.mode = 2;
  hk.experiment_id = 513;
  hk.battery_v = 7.4f;
  for (int i = 0; i < 6; ++i) hk.temp_c[i] = 20.0f + static_cast<float>(i);
  hk.packets_generated = 0xFFFFFFFFu;
  REQUIRE(writer.write(hk) == WriteResult::kOk);

  aosat_topics_Hk got{};
  std::size_t n = 0;
  REQUIRE(wait_until([&] {
    n += reader.take_each([&](const aosat_topics_Hk& s, const dds_sample_info_t&) { got = s; });
    return n == 1;
  }));
  CHECK(got.meta.pass_id == 7);
  CHECK(got.meta.sclk_ticks == hk.meta.sclk_ticks);
  CHECK(got.meta.t_tai_ns == hk.meta.t_tai_ns);
  CHECK(got.meta.sequence_count == 16383);
  CHECK(got.mode == 2);
  CHECK(got.experiment_id == 513);
  CHECK(got.battery_v == 7.4f);
  CHECK(got.temp_c[5] == 25.0f);
  CHECK(got.packets_generated == 0xFFFFFFFFu);
}

TEST_CASE("Image bytes (a full 640x480 mono8 frame) arrive bit-exact", "[dds]") {
  auto topic = node().topic<aosat_topics_Image>("test_entity_image");
  auto reader = node().reader(topic);
  auto writer = node().writer(topic);
  REQUIRE(wait_until([&] { return writer.matched_readers() == 1; }));

  std::vector<std::uint8_t> pixels(640 * 480);
  for (std::size_t i = 0; i < pixels.size(); ++i)
    pixels[i] = static_cast<std::uint8_t>(i * 131 + 7);
  aosat_topics_Image img{};
  img.camera = 3;
  img.image_no = 42;
  img.width = 640;
  img.height = 480;
  img.bytes._buffer = pixels.data();
  img.bytes._length = img.bytes._maximum = static_cast<std::uint32_t>(pixels.size());
  img.bytes._release = false;
  REQUIRE(writer.write(img) == WriteResult::kOk);

  std::vector<std::uint8_t> got;
  int camera = -1;
  REQUIRE(wait_until([&] {
    reader.take_each([&](const aosat_topics_Image& s, const dds_sample_info_t&) {
      camera = s.camera;
      got.assign(s.bytes._buffer, s.bytes._buffer + s.bytes._length);
    });
    return !got.empty();
  }));
  CHECK(camera == 3);
  CHECK(got == pixels);
}

TEST_CASE("WaitSet wakes on data with the reader's tag and times out without", "[dds]") {
  auto topic = node().topic<aosat_topics_PenSample>("test_entity_waitset");
  auto reader = node().reader(topic);
  auto writer = node().writer(topic);
  WaitSet ws(node().participant());
  ws.attach_data(reader, 77);
  REQUIRE(wait_until([&] { return writer.matched_readers() == 1; }));

  const auto t0 = std::chrono::steady_clock::now();
  CHECK(ws.wait(50ms).empty());
  CHECK(std::chrono::steady_clock::now() - t0 >= 45ms);

  aosat_topics_PenSample pen{};
  pen.force_n = 1.5f;
  writer.write(pen);
  const auto tags = ws.wait(5s);
  REQUIRE(tags.size() == 1);
  CHECK(tags[0] == 77);
  float force = 0;
  CHECK(reader.take_each([&](const aosat_topics_PenSample& s, const dds_sample_info_t&) {
    force = s.force_n;
  }) == 1);
  CHECK(force == 1.5f);
}

TEST_CASE("keyed IMU topic keeps instances apart and a keep-all reader loses nothing", "[dds]") {
  auto topic = node().topic<aosat_topics_ImuSample>("test_entity_imu");
  auto reader = node().reader(topic);
  auto writer = node().writer(topic);
  REQUIRE(wait_until([&] { return writer.matched_readers() == 1; }));
  constexpr int kPerImu = 5000;
  for (int i = 0; i < kPerImu; ++i) {
    for (std::uint8_t imu = 0; imu < 2; ++imu) {
      aosat_topics_ImuSample s{};
      s.imu_id = imu;
      s.meta.sclk_ticks = static_cast<std::uint64_t>(i);
      REQUIRE(writer.write(s) == WriteResult::kOk);
    }
  }
  std::array<std::vector<std::uint64_t>, 2> seen;
  REQUIRE(wait_until([&] {
    reader.take_each(
        [&](const aosat_topics_ImuSample& s, const dds_sample_info_t&) {
          seen.at(s.imu_id).push_back(s.meta.sclk_ticks);
        },
        100000);
    return seen[0].size() + seen[1].size() >= 2 * kPerImu;
  }));
  std::vector<std::uint64_t> expect(kPerImu);
  std::iota(expect.begin(), expect.end(), 0);
  CHECK(seen[0] == expect);  // in order, once each
  CHECK(seen[1] == expect);
  CHECK(reader.samples_lost() == 0);
}

TEST_CASE("health heartbeat carries counters and increments", "[dds]") {
  HealthPublisher health(node(), "testd", 10ms);
  auto topic = node().topic<aosat_topics_Health>(topic::kHealth);
  auto reader = node().reader(topic);
  health.set_counter("samples_out", 12345);
  health.set_state(aosat_topics_RUNNING);
  REQUIRE(health.tick());
  CHECK_FALSE(health.tick());  // inside the period: no beat
  std::this_thread::sleep_for(15ms);
  health.set_counter("samples_out", 12346);
  REQUIRE(health.tick());
  std::vector<std::uint64_t> beats, values;
  std::string name;
  REQUIRE(wait_until([&] {
    reader.take_each([&](const aosat_topics_Health& h, const dds_sample_info_t&) {
      beats.push_back(h.heartbeat);
      REQUIRE(h.counters._length == 1);
      name = h.counters._buffer[0].name;
      values.push_back(h.counters._buffer[0].value);
      CHECK(std::string(h.daemon) == "testd");
      CHECK(h.state == aosat_topics_RUNNING);
    });
    return !beats.empty() && beats.back() == 2;
  }));
  CHECK(name == "samples_out");
  CHECK(values.back() == 12346);
}

TEST_CASE("C API errors become DdsError naming the call", "[dds]") {
  try {
    Participant p(DDS_DOMAIN_DEFAULT - 1);  // 0xFFFFFFFE: not a valid domain id
    FAIL("participant on an invalid domain was created");
  } catch (const DdsError& e) {
    CHECK(std::string(e.what()).find("dds_create_participant") != std::string::npos);
    CHECK(e.code() < 0);
  }
  // A topic name with characters DDS forbids.
  CHECK_THROWS_WITH(node().topic<aosat_topics_Hk>("bad topic name!"),
                    Catch::Contains("dds_create_topic bad topic name!"));
}

TEST_CASE("entities created and destroyed in a loop leave no participant behind", "[dds]") {
  node();  // the process's own participant, on the loopback domain (CTest runs each case alone)
  for (int i = 0; i < 20; ++i) {
    Participant p(test::private_domain_id());
    Topic<aosat_topics_Skin> t(p, "test_entity_churn");
    Writer<aosat_topics_Skin> w(p, t);
    Reader<aosat_topics_Skin> r(p, t);
    WaitSet ws(p);
    ws.attach_data(r, 1);
    Participant moved = std::move(p);
    CHECK_FALSE(p);
    CHECK(moved);
  }
  // Only this process's Node participant remains on the domain.
  dds_entity_t handles[8];
  const dds_return_t n = dds_lookup_participant(test::private_domain_id(), handles, 8);
  CHECK(n == 1);
}
