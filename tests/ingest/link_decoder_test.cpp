// LinkDecoder, the whole link layer, against the independent emulator encoder and the fault
// injector (ICD 1-3; CCSDS 131.0-B, 132.0-B, 133.0-B).
#include "aosat/ingest/link_decoder.hpp"

#include <catch2/catch.hpp>

#include "aosat/emulator/fault_injection.hpp"
#include "link_test_support.hpp"

using namespace aosat;
using aosat::ingest::RejectCause;

namespace {

[[maybe_unused]] std::size_t frames_lost(const ingest::DecodeStats& s) {
  return s.rejects(RejectCause::kRsUncorrectable) + s.rejects(RejectCause::kCrc);
}

void require_exact(const test::Pass& pass, const test::Decoded& d) {
  for (const auto& [vc, sent] : pass.packets) {
    const auto& got = d.packets.count(vc) ? d.packets.at(vc) : std::vector<ingest::SpacePacket>{};
    REQUIRE(got.size() == sent.size());
    for (std::size_t i = 0; i < sent.size(); ++i) REQUIRE(got[i].bytes == sent[i]);
  }
}

}  // namespace

TEST_CASE("packets spanning frames on three VCs round-trip exactly", "[link_decoder]") {
  const auto pass = test::make_pass(11, 60, 3000);
  const auto d = test::decode(pass.cadus);
  require_exact(pass, d);
  const auto& s = d.stats;
  CHECK(s.bytes_in == pass.cadus.size());
  CHECK(s.bytes_skipped == 0);
  CHECK(s.cadus_synced == pass.frame_count());
  CHECK(s.codeblocks_clean == pass.frame_count());
  CHECK(s.frames_ok == pass.frame_count());
  CHECK(s.frames_idle ==
        static_cast<std::size_t>(std::count(pass.frame_vc.begin(), pass.frame_vc.end(), 7)));
  for (int vc : {0, 1, 2, 7}) {
    CHECK(s.frames_per_vc[vc] ==
          static_cast<std::size_t>(std::count(pass.frame_vc.begin(), pass.frame_vc.end(), vc)));
  }
  CHECK(s.packets_idle == d.idle_packets);
  for (std::size_t c = 0; c < ingest::kRejectCauseCount; ++c) CHECK(s.rejected[c] == 0);
}

TEST_CASE("ERT of a packet is the link clock at its first frame's CADU", "[link_decoder]") {
  const auto pass = test::make_pass(12, 20, 2500, 0.0);
  ingest::LinkDecoderConfig cfg;
  cfg.clock.t_start_tai_ns = 800'000'000'000'000'000;
  cfg.clock.bit_rate_bps = 2.0e6;
  const auto d = test::decode(pass.cadus, 3, cfg);
  require_exact(pass, d);
  // The first packet of each VC starts in that VC's first frame.
  for (int vc : {0, 1, 2}) {
    const auto first =
        std::find(pass.frame_vc.begin(), pass.frame_vc.end(), vc) - pass.frame_vc.begin();
    const auto& p = d.packets.at(vc).front();
    CHECK(p.stream_offset == static_cast<std::uint64_t>(first) * ingest::kCaduBytes);
    CHECK(p.t_ert_ns == cfg.clock.t_start_tai_ns +
                            static_cast<std::int64_t>(first) * 1279 * 8 * 500);  // 500 ns a bit
  }
  for (const auto& [vc, list] : d.packets) {
    for (const auto& p : list) {
      CHECK(p.stream_offset % ingest::kCaduBytes == 0);
      CHECK(p.t_ert_ns == cfg.clock.ert_ns(p.stream_offset));
    }
  }
}
