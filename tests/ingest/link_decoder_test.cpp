// LinkDecoder, the whole link layer, against the independent emulator encoder and the fault
// injector (ICD 1-3; CCSDS 131.0-B, 132.0-B, 133.0-B).
#include "aosat/ingest/link_decoder.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <numeric>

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

TEST_CASE("up to 16 symbol errors per codeword, spread or in bursts, lose no frame",
          "[link_decoder]") {
  auto pass = test::make_pass(13, 40, 2000);
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> nonzero(1, 255);
  const std::size_t n = pass.frame_count();
  for (std::size_t c = 0; c < n; ++c) {
    std::uint8_t* block = pass.cadus.data() + c * ingest::kCaduBytes + ingest::kAsmBytes;
    if (c % 2 == 0) {
      // Spread: 16 distinct random symbols of each codeword.
      for (std::size_t j = 0; j < 5; ++j) {
        std::vector<std::size_t> pos(255);
        std::iota(pos.begin(), pos.end(), 0);
        std::shuffle(pos.begin(), pos.end(), rng);
        for (std::size_t e = 0; e < 16; ++e)
          block[j + 5 * pos[e]] ^= static_cast<std::uint8_t>(nonzero(rng));
      }
    } else {
      // Burst: 80 consecutive bytes are 16 symbols of each of the 5 interleaved codewords.
      std::uniform_int_distribution<std::size_t> start(0, ingest::kCodeblockBytes - 80);
      const std::size_t s = start(rng);
      for (std::size_t k = s; k < s + 80; ++k) block[k] ^= static_cast<std::uint8_t>(nonzero(rng));
    }
  }
  const auto d = test::decode(pass.cadus);
  require_exact(pass, d);
  CHECK(d.stats.frames_ok == n);
  CHECK(d.stats.codeblocks_corrected == n);
  CHECK(d.stats.rs_symbols_corrected == n * 80);
  CHECK(frames_lost(d.stats) == 0);
}

TEST_CASE("beyond RS capacity the frames lost are the frames damaged beyond repair",
          "[link_decoder]") {
  for (std::uint32_t seed : {21u, 22u, 23u}) {
    const auto pass = test::make_pass(seed, 40, 2500);
    // Two clean CADUs first, so acquisition does not depend on the noise.
    const std::size_t head = 2 * ingest::kCaduBytes;
    emulator::FaultConfig fc;
    fc.seed = seed;
    fc.bit_error_rate = 6e-3;  // about 12 symbol errors per codeword: some beyond 16
    fc.burst_probability = 0.2;
    fc.burst_length_bytes = 40;
    emulator::FaultInjector inj(fc);
    emulator::FaultReport rep;
    auto damaged = inj.apply(std::span(pass.cadus).subspan(head), rep);
    std::vector<std::uint8_t> stream(pass.cadus.begin(), pass.cadus.begin() + head);
    stream.insert(stream.end(), damaged.begin(), damaged.end());
    const auto d = test::decode(stream, seed);
    INFO("seed " << seed << ", CADUs damaged beyond RS " << rep.count_beyond_rs());
    REQUIRE(rep.count_beyond_rs() > 0);
    REQUIRE(rep.count_beyond_rs() < rep.cadus.size());
    CHECK(d.stats.cadus_synced == pass.frame_count());
    CHECK(frames_lost(d.stats) == rep.count_beyond_rs());
    CHECK(d.stats.frames_ok == pass.frame_count() - rep.count_beyond_rs());
    for (const auto& [vc, got] : d.packets)
      CHECK(test::is_exact_subsequence(got, pass.packets.at(vc)));
  }
}

TEST_CASE("garbage between CADUs costs no frame and is counted as skipped", "[link_decoder]") {
  const auto pass = test::make_pass(31, 30, 2000);
  emulator::FaultConfig fc;
  fc.seed = 3;
  fc.garbage_probability = 0.3;
  fc.max_garbage_bytes = 3000;
  emulator::FaultInjector inj(fc);
  emulator::FaultReport rep;
  const auto stream = inj.apply(pass.cadus, rep);
  const auto d = test::decode(stream);
  REQUIRE(rep.garbage_bytes > 0);
  require_exact(pass, d);
  CHECK(d.stats.frames_ok == pass.frame_count());
  CHECK(d.stats.bytes_skipped == rep.garbage_bytes);
  const auto episodes =
      std::count_if(rep.cadus.begin(), rep.cadus.end(),
                    [](const emulator::CaduFate& f) { return f.garbage_before > 0; });
  CHECK(d.stats.rejects(RejectCause::kLostSync) == static_cast<std::uint64_t>(episodes));
}

TEST_CASE("byte slips lose only the slipped CADU: re-sync within one CADU", "[link_decoder]") {
  const auto pass = test::make_pass(41, 40, 2000);
  emulator::FaultConfig fc;
  fc.seed = 9;
  fc.slip_probability = 0.08;
  fc.max_slip_bytes = 16;
  emulator::FaultInjector inj(fc);
  emulator::FaultReport rep;
  const auto stream = inj.apply(pass.cadus, rep);
  REQUIRE(rep.count_slipped() > 3);
  const auto d = test::decode(stream);
  // A slip inside a codeblock is beyond RS unless it sits in its last few bytes; every other
  // CADU is decoded, i.e. the decoder is back in sync at the next ASM.
  CHECK(frames_lost(d.stats) == rep.count_beyond_rs());
  CHECK(d.stats.frames_ok == pass.frame_count() - rep.count_beyond_rs());
  for (const auto& [vc, got] : d.packets)
    CHECK(test::is_exact_subsequence(got, pass.packets.at(vc)));
}

TEST_CASE("a truncated stream ends cleanly, the partial CADU counted as skipped",
          "[link_decoder]") {
  const auto pass = test::make_pass(51, 10, 1500, 0.0);
  const std::size_t keep = 5 * ingest::kCaduBytes + 700;
  std::vector<std::uint8_t> stream(pass.cadus.begin(), pass.cadus.begin() + keep);
  // A truncated CADU in mid-stream, then intact ones: the next ASM is found inside the bytes read.
  stream.insert(stream.end(), pass.cadus.begin() + 6 * ingest::kCaduBytes, pass.cadus.end());
  const auto d = test::decode(stream);
  CHECK(d.stats.frames_ok == pass.frame_count() - 1);
  CHECK(d.stats.rejects(RejectCause::kRsUncorrectable) == 1);
  CHECK(d.stats.rejects(RejectCause::kLostSync) == 1);
  for (const auto& [vc, got] : d.packets)
    CHECK(test::is_exact_subsequence(got, pass.packets.at(vc)));

  std::vector<std::uint8_t> cut(pass.cadus.begin(), pass.cadus.begin() + keep);
  const auto e = test::decode(cut);
  CHECK(e.stats.frames_ok == 5);
  CHECK(e.stats.bytes_skipped == 700);
  CHECK(e.stats.rejects(RejectCause::kBadLength) <= 3);  // at most one partial packet per VC
}

TEST_CASE("dropped CADUs are VC frame-count gaps: counted, partial packets discarded",
          "[link_decoder]") {
  const auto pass = test::make_pass(61, 60, 3000, 0.0);
  const std::size_t n = pass.frame_count();
  // Drop CADUs in the middle only: a gap is seen when the VC's next frame arrives.
  std::vector<bool> drop(n, false);
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::size_t c = n / 10; c < n - n / 10; ++c) drop[c] = u(rng) < 0.05;
  std::vector<std::uint8_t> stream;
  for (std::size_t c = 0; c < n; ++c) {
    if (drop[c]) continue;
    const auto* p = pass.cadus.data() + c * ingest::kCaduBytes;
    stream.insert(stream.end(), p, p + ingest::kCaduBytes);
  }
  // Expected: per VC, each run of consecutive dropped frames of that VC is one gap.
  std::size_t dropped = 0, gaps = 0;
  for (int vc : {0, 1, 2}) {
    bool in_run = false;
    for (std::size_t c = 0; c < n; ++c) {
      if (pass.frame_vc[c] != vc) continue;
      if (drop[c]) {
        ++dropped;
        if (!in_run) ++gaps;
      }
      in_run = drop[c];
    }
  }
  REQUIRE(gaps > 2);
  const auto d = test::decode(stream);
  CHECK(d.stats.frames_lost_in_gaps == dropped);
  CHECK(d.stats.rejects(RejectCause::kFrameGap) == gaps);
  CHECK(d.stats.rejects(RejectCause::kBadLength) == 0);
  std::size_t got_total = 0, sent_total = 0;
  for (const auto& [vc, got] : d.packets) {
    CHECK(test::is_exact_subsequence(got, pass.packets.at(vc)));
    got_total += got.size();
    sent_total += pass.packets.at(vc).size();
  }
  CHECK(got_total < sent_total);
  CHECK(got_total > sent_total / 2);
}

TEST_CASE("frames of a foreign spacecraft are counted and ignored", "[link_decoder]") {
  auto pass = test::make_pass(71, 20, 2000, 0.0);
  emulator::LinkEncoder other(0x123);
  std::mt19937 rng(2);
  std::vector<std::uint8_t> stream;
  std::size_t foreign = 0;
  for (std::size_t c = 0; c < pass.frame_count(); ++c) {
    const auto* p = pass.cadus.data() + c * ingest::kCaduBytes;
    stream.insert(stream.end(), p, p + ingest::kCaduBytes);
    if (c % 3 == 0) {
      // Same VC numbers, its own counts: must not disturb our VCs' counts or reassembly.
      other.queue_packet(static_cast<std::uint8_t>(c % 3), test::make_packet(0x010, 0, 900, rng));
      other.emit_frame(static_cast<std::uint8_t>(c % 3), stream);
      ++foreign;
    }
  }
  const auto d = test::decode(stream);
  require_exact(pass, d);
  CHECK(d.stats.rejects(RejectCause::kForeignSpacecraft) == foreign);
  CHECK(d.stats.rejects(RejectCause::kFrameGap) == 0);
  CHECK(d.stats.frames_ok == pass.frame_count());
}

TEST_CASE("single-byte corruption sweep of a fixture CADU", "[link_decoder]") {
  const auto pass = test::make_pass(81, 3, 1000, 0.0);
  REQUIRE(pass.frame_count() >= 3);
  std::vector<std::uint8_t> three(pass.cadus.begin(), pass.cadus.begin() + 3 * ingest::kCaduBytes);
  for (std::size_t k = 0; k < ingest::kCaduBytes; ++k) {
    auto s = three;
    // In the ASM one wrong bit is within the flywheel's tolerance; in the codeblock a whole byte
    // is one symbol error, corrected by RS.
    s[ingest::kCaduBytes + k] ^= k < ingest::kAsmBytes ? 0x10 : 0xFF;
    const auto d = test::decode(s, static_cast<std::uint32_t>(k));
    INFO("byte " << k);
    REQUIRE(d.stats.frames_ok == 3);
    REQUIRE(d.stats.rs_symbols_corrected == (k < ingest::kAsmBytes ? 0u : 1u));
    REQUIRE(d.stats.bytes_skipped == 0);
  }
  // A whole wrong ASM byte (8 bit errors) loses that CADU only.
  auto s = three;
  s[ingest::kCaduBytes] ^= 0xFF;
  const auto d = test::decode(s);
  CHECK(d.stats.frames_ok == 2);
  CHECK(d.stats.rejects(RejectCause::kLostSync) == 1);
  CHECK(d.stats.bytes_skipped == ingest::kCaduBytes);
}

TEST_CASE("random bytes never crash the decoder and yield no frame", "[link_decoder]") {
  std::mt19937 rng(99);
  std::vector<std::uint8_t> junk(200'000);
  for (auto& b : junk) b = static_cast<std::uint8_t>(rng());
  const auto d = test::decode(junk);
  CHECK(d.stats.frames_ok == 0);
  CHECK(d.stats.bytes_skipped + d.stats.cadus_synced * ingest::kCaduBytes >= junk.size() - 3);
}

TEST_CASE("fast clean check and libfec-only decoding give the same result", "[link_decoder]") {
  const auto pass = test::make_pass(91, 30, 2500);
  emulator::FaultConfig fc;
  fc.seed = 91;
  fc.bit_error_rate = 5e-3;
  emulator::FaultReport rep;
  const auto stream = emulator::FaultInjector(fc).apply(pass.cadus, rep);
  ingest::LinkDecoderConfig peer_cfg;
  peer_cfg.rs_fast_clean_check = false;
  const auto a = test::decode(stream, 1);
  const auto b = test::decode(stream, 1, peer_cfg);
  CHECK(a.stats.frames_ok == b.stats.frames_ok);
  CHECK(a.stats.rs_symbols_corrected == b.stats.rs_symbols_corrected);
  CHECK(a.stats.rejected == b.stats.rejected);
  CHECK(a.stats.codeblocks_clean + a.stats.codeblocks_corrected ==
        b.stats.codeblocks_clean + b.stats.codeblocks_corrected);
  for (const auto& [vc, got] : a.packets) {
    REQUIRE(b.packets.count(vc) == 1);
    REQUIRE(got.size() == b.packets.at(vc).size());
    for (std::size_t i = 0; i < got.size(); ++i) CHECK(got[i].bytes == b.packets.at(vc)[i].bytes);
  }
}
