// Receiver: LinkDecoder -> TelemetryDecoder with merged statistics.
#include <catch2/catch.hpp>

#include "aosat/ingest/receiver.hpp"
#include "app_fixtures.hpp"

using namespace aosat::ingest;

TEST_CASE("merged stats take link counters from the link and packet counters from the app",
          "[receiver]") {
  DecodeStats link, app;
  link.bytes_in = 12790;
  link.frames_ok = 10;
  link.rejects(RejectCause::kCrc) = 2;
  link.rejects(RejectCause::kBadLength) = 1;  // partial packet at a frame gap
  app.packets_ok = 33;
  app.packets_idle = 4;
  app.samples_out = 120;
  app.images_out = 1;
  app.rejects(RejectCause::kBadLength) = 2;
  app.rejects(RejectCause::kDuplicate) = 5;
  const DecodeStats m = merge_stats(link, app);
  CHECK(m.bytes_in == 12790);
  CHECK(m.frames_ok == 10);
  CHECK(m.packets_ok == 33);
  CHECK(m.packets_idle == 4);
  CHECK(m.samples_out == 120);
  CHECK(m.images_out == 1);
  CHECK(m.rejects(RejectCause::kCrc) == 2);
  CHECK(m.rejects(RejectCause::kBadLength) == 3);
  CHECK(m.rejects(RejectCause::kDuplicate) == 5);
}

TEST_CASE("an empty or garbage stream decodes to nothing without crashing", "[receiver]") {
  aosat::ingest::test::Recorder sink;
  Receiver rx({}, TelemetryDictionary::embedded_default(), sink);
  std::vector<std::uint8_t> junk(5000);
  for (std::size_t k = 0; k < junk.size(); ++k) junk[k] = static_cast<std::uint8_t>(k * 131 + 7);
  rx.push(junk);
  rx.finish();
  CHECK(sink.samples.empty());
  CHECK(rx.stats().bytes_in == 5000);
  CHECK(rx.stats().packets_ok == 0);
}
