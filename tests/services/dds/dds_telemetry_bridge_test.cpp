// services/dds/src/telemetry_bridge.cpp: every sample and image an emulated pass decodes to,
// published on its topic and read back by a subscriber in another participant, is the same
// ingest::Sample (values exact, same alternative of the variant) and DecodedImage; counts per
// stream match the decoder's; bad dictionaries are named.
#include <catch2/catch.hpp>

#include <chrono>
#include <map>
#include <thread>

#include "aosat/dds/telemetry_bridge.hpp"
#include "aosat/emulator/pass_emulator.hpp"
#include "aosat/ingest/receiver.hpp"
#include "dds_test_util.hpp"

using namespace aosat;
using namespace std::chrono_literals;

namespace {

struct Collect : ingest::TelemetrySink {
  std::map<std::string, std::vector<ingest::Sample>> samples;
  std::vector<ingest::DecodedImage> images;
  ingest::TelemetrySink* forward = nullptr;
  void on_sample(const ingest::StreamDef& d, const ingest::Sample& s) override {
    samples[d.name].push_back(s);
    if (forward) forward->on_sample(d, s);
  }
  void on_image(const ingest::DecodedImage& i) override {
    images.push_back(i);
    if (forward) forward->on_image(i);
  }
  void on_time_correlation(const ingest::TimeCorrelation& f) override {
    if (forward) forward->on_time_correlation(f);
  }
};

}  // namespace

TEST_CASE("a decoded pass crosses DDS sample for sample, value for value", "[dds][bridge]") {
  const auto dict = ingest::TelemetryDictionary::embedded_default();
  dds::Node node(dds::test::loopback_config());
  dds::TelemetrySubscriber sub(node, dict);
  Collect sent;
  dds::TelemetryPublisher pub(node, dict, 42);
  sent.forward = &pub;

  emulator::PassConfig pc;
  pc.duration_s = 20.0;
  pc.recorded_s = 20.0;
  pc.playback_age_s = 30.0;
  pc.image_rate_hz = 0.5;
  pc.skin_rate_hz = 10.0;
  emulator::PassEmulator emu(pc);
  const std::vector<std::uint8_t> bytes = emu.run_to_bytes();
  ingest::LinkDecoderConfig lc;
  lc.clock.bit_rate_bps = pc.bit_rate_bps;
  lc.clock.t_start_tai_ns = pc.pass_start_tai_ns;
  ingest::Receiver rx(lc, dict, sent);
  rx.push(bytes);
  rx.finish();
  REQUIRE(pub.write_timeouts() == 0);
  REQUIRE(pub.unpublished_streams() == 0);

  std::size_t expected = sent.images.size();
  for (const auto& [k, v] : sent.samples) expected += v.size();
  REQUIRE(expected > 1000);

  std::size_t n = 0;
  std::map<std::string, std::vector<ingest::Sample>> got;
  std::vector<ingest::DecodedImage> got_images;
  std::uint32_t pass_id = 0;
  dds::TelemetrySubscriber::Handlers h;
  h.sample = [&](const ingest::StreamDef& d, const ingest::Sample& s, std::uint32_t p) {
    got[d.name].push_back(s);
    pass_id = p;
    ++n;
  };
  h.image = [&](const ingest::DecodedImage& i, std::uint32_t) {
    got_images.push_back(i);
    ++n;
  };
  std::size_t fits = 0;
  h.time_correlation = [&](const ingest::TimeCorrelation& f, std::uint32_t) {
    fits += f.valid() ? 1 : 0;
  };
  const auto end = std::chrono::steady_clock::now() + 20s;
  while (n < expected && std::chrono::steady_clock::now() < end) sub.poll(h, 100ms);
  REQUIRE(n == expected);
  CHECK(pass_id == 42);
  CHECK(sub.samples_lost() == 0);
  CHECK(fits >= 1);  // the status class keeps the latest fit for us

  for (const auto& [stream, samples] : sent.samples) {
    INFO("stream " << stream);
    const auto& g = got[stream];
    REQUIRE(g.size() == samples.size());
    // Within one topic instance DDS keeps writer order.
    for (std::size_t i = 0; i < samples.size(); ++i) {
      REQUIRE(g[i].sclk_ticks == samples[i].sclk_ticks);
      REQUIRE(g[i].t_tai_ns == samples[i].t_tai_ns);
      REQUIRE(g[i].from.sequence_count == samples[i].from.sequence_count);
      REQUIRE(g[i].from.vc == samples[i].from.vc);
      REQUIRE(g[i].from.packet_hash == samples[i].from.packet_hash);
      REQUIRE(g[i].values == samples[i].values);
    }
  }
  // Images are keyed by camera: order is kept per camera only.
  REQUIRE(got_images.size() == sent.images.size());
  REQUIRE(!sent.images.empty());
  std::map<std::pair<int, std::uint32_t>, const ingest::DecodedImage*> by_no;
  for (const auto& i : got_images) by_no[{i.camera, i.image_no}] = &i;
  for (const auto& i : sent.images) {
    INFO("camera " << int(i.camera) << " image " << i.image_no);
    const auto it = by_no.find({i.camera, i.image_no});
    REQUIRE(it != by_no.end());
    CHECK(it->second->sclk_ticks == i.sclk_ticks);
    CHECK(it->second->encoding == i.encoding);
    CHECK(it->second->width == i.width);
    CHECK((it->second->bytes == i.bytes));  // parenthesised: no 300 kB expansion on failure
  }
}

TEST_CASE("a dictionary whose stream lacks a field the topic needs is named", "[dds][bridge]") {
  const std::string text = R"(
[time]
tai_minus_utc_s = 37
[[packet]]
apid = 0x030
name = "PEN"
kind = "sampled"
count = { name = "n", type = "u8", min = 1, max = 16 }
period = { name = "period_us", type = "u16", unit = "us" }
fields = [
  { name = "position_mm", type = "f32", unit = "mm" },
  { name = "force_n", type = "f32", unit = "N" },
]
)";
  const auto dict = ingest::TelemetryDictionary::parse(text, "pen_only.toml");
  dds::Node node(dds::test::loopback_config());
  CHECK_THROWS_WITH(dds::TelemetryPublisher(node, dict, 1),
                    Catch::Contains("stream PEN") && Catch::Contains("'status'"));
}
