// Link-layer decode throughput on one core: MB/s of CADU bytes through the whole LinkDecoder
// (sync, derandomize, RS, CRC, frames, packets), clean and at BER 1e-4, with libfec decoding
// every codeword as the peer in the same run. Goals: >= 150 MB/s clean, >= 50 MB/s at 1e-4.
// Usage: decode_throughput [--cadus N] [--repeat R] [--out FILE]
#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <time.h>

#include "aosat/emulator/fault_injection.hpp"
#include "aosat/emulator/link_encoder.hpp"
#include "aosat/ingest/link_decoder.hpp"
#include "derandomizer.hpp"
#include "reed_solomon.hpp"

using namespace aosat;

namespace {

// Thread CPU time: the machine is shared, and what we want is the throughput of one core.
double cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// A pass-like mix (ICD 4): HK and events on VC 0, image segments on VC 1, IMU/PEN/SKIN-sized
// packets on VC 2, 5 % idle frames.
std::vector<std::uint8_t> make_stream(std::size_t n_cadus, std::uint32_t seed) {
  std::mt19937 rng(seed);
  emulator::LinkEncoder enc;
  std::vector<std::uint8_t> out;
  out.reserve(n_cadus * ingest::kCaduBytes);
  std::uint16_t seq = 0;
  auto packet = [&](std::uint16_t apid, std::size_t total) {
    std::vector<std::uint8_t> p(total);
    for (auto& b : p) b = static_cast<std::uint8_t>(rng());
    p[0] = static_cast<std::uint8_t>(0x08 | (apid >> 8));
    p[1] = static_cast<std::uint8_t>(apid & 0xFF);
    p[2] = static_cast<std::uint8_t>(0xC0 | ((seq >> 8) & 0x3F));
    p[3] = static_cast<std::uint8_t>(seq++ & 0xFF);
    p[4] = static_cast<std::uint8_t>((total - 7) >> 8);
    p[5] = static_cast<std::uint8_t>((total - 7) & 0xFF);
    return p;
  };
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::size_t c = 0; c < n_cadus; ++c) {
    const double r = u(rng);
    std::uint8_t vc = r < 0.05 ? 7 : (r < 0.15 ? 0 : (r < 0.55 ? 1 : 2));
    if (vc == 0) {
      while (enc.pending_bytes(0) < 1107) enc.queue_packet(0, packet(0x010, 68));
    } else if (vc == 1) {
      while (enc.pending_bytes(1) < 1107) enc.queue_packet(1, packet(0x060, 4108));
    } else if (vc == 2) {
      while (enc.pending_bytes(2) < 1107) enc.queue_packet(2, packet(0x020, 29 + 10 * 26));
    }
    enc.emit_frame(vc, out);
  }
  return out;
}

struct Result {
  double mb_s = 0;
  ingest::DecodeStats stats;
  std::uint64_t packets = 0;
};

Result run_chain(const std::vector<std::uint8_t>& stream, bool fast, int repeat) {
  Result best;
  for (int r = 0; r < repeat; ++r) {
    std::uint64_t packets = 0;
    ingest::LinkDecoderConfig cfg;
    cfg.rs_fast_clean_check = fast;
    ingest::LinkDecoder dec(cfg, [&](const ingest::SpacePacket&) { ++packets; });
    const double t0 = cpu_seconds();
    constexpr std::size_t kChunk = 64 * 1024;  // a TCP read's worth
    for (std::size_t i = 0; i < stream.size(); i += kChunk) {
      dec.push(
          std::span<const std::uint8_t>(stream.data() + i, std::min(kChunk, stream.size() - i)));
    }
    dec.finish();
    const double s = cpu_seconds() - t0;
    const double mb_s = static_cast<double>(stream.size()) / s / 1e6;
    if (mb_s > best.mb_s) {
      best.mb_s = mb_s;
      best.stats = dec.stats();
      best.packets = packets;
    }
  }
  return best;
}

// The RS stage alone on derandomized codeblocks (copy included, as in the chain).
double run_rs_stage(const std::vector<std::uint8_t>& stream, bool fast, int repeat) {
  std::vector<std::array<std::uint8_t, ingest::kCodeblockBytes>> blocks(stream.size() /
                                                                        ingest::kCaduBytes);
  for (std::size_t c = 0; c < blocks.size(); ++c) {
    std::memcpy(blocks[c].data(), stream.data() + c * ingest::kCaduBytes + ingest::kAsmBytes,
                ingest::kCodeblockBytes);
    ingest::derandomize(blocks[c]);
  }
  double best = 0;
  std::array<std::uint8_t, ingest::kCodeblockBytes> work;
  for (int r = 0; r < repeat; ++r) {
    int ok = 0;
    const double t0 = cpu_seconds();
    for (const auto& b : blocks) {
      work = b;
      ok +=
          (fast ? ingest::rs_decode_codeblock(work) : ingest::rs_decode_codeblock_libfec(work)).ok;
    }
    const double s = cpu_seconds() - t0;
    if (ok < 0) std::puts("");  // keeps the loop from being optimised away
    best = std::max(best, static_cast<double>(blocks.size() * ingest::kCaduBytes) / s / 1e6);
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t n_cadus = 6000;
  int repeat = 5;
  std::string out_path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cadus" && i + 1 < argc) {
      n_cadus = std::stoul(argv[++i]);
    } else if (a == "--repeat" && i + 1 < argc) {
      repeat = std::stoi(argv[++i]);
    } else if (a == "--out" && i + 1 < argc) {
      out_path = argv[++i];
    } else {
      std::fprintf(stderr, "usage: %s [--cadus N] [--repeat R] [--out FILE]\n", argv[0]);
      return 2;
    }
  }
  const auto clean = make_stream(n_cadus, 1);
  emulator::FaultConfig fc;
  fc.seed = 2;
  fc.bit_error_rate = 1e-4;
  emulator::FaultReport rep;
  const auto noisy = emulator::FaultInjector(fc).apply(clean, rep);
  double sym = 0;
  for (const auto& f : rep.cadus) {
    for (int e : f.symbol_errors) sym += e;
  }
  sym /= 5.0 * static_cast<double>(rep.cadus.size());

  std::string table;
  char line[512];
  auto add = [&](const char* fmt, auto... args) {
    std::snprintf(line, sizeof line, fmt, args...);
    table += line;
  };
  add("# link-layer decode throughput, MB of CADUs per second of one thread's CPU time, %zu CADUs "
      "(%.1f MB) per stream, best of %d\n",
      n_cadus, static_cast<double>(clean.size()) / 1e6, repeat);
  add("# BER 1e-4 stream: %zu bits flipped, %.3f symbol errors per codeword on average, "
      "%zu CADUs beyond RS\n",
      rep.bits_flipped, sym, rep.count_beyond_rs());
  add("# goals: >= 150 MB/s clean, >= 50 MB/s at BER 1e-4 (chain, fast check)\n");
  add("%-10s %-24s %10s %10s %8s %9s %9s %9s\n", "stream", "decoder", "MB/s", "peer MB/s", "ratio",
      "frames", "lost", "packets");
  for (int s = 0; s < 2; ++s) {
    const auto& stream = s == 0 ? clean : noisy;
    const char* name = s == 0 ? "clean" : "BER 1e-4";
    const Result fast = run_chain(stream, true, repeat);
    const Result peer = run_chain(stream, false, repeat);
    const auto lost = [](const ingest::DecodeStats& st) {
      return st.rejects(ingest::RejectCause::kRsUncorrectable) +
             st.rejects(ingest::RejectCause::kCrc);
    };
    add("%-10s %-24s %10.1f %10.1f %8.2f %9llu %9llu %9llu\n", name, "chain (fast check)",
        fast.mb_s, peer.mb_s, fast.mb_s / peer.mb_s,
        static_cast<unsigned long long>(fast.stats.frames_ok),
        static_cast<unsigned long long>(lost(fast.stats)),
        static_cast<unsigned long long>(fast.packets));
    add("%-10s %-24s %10.1f %10s %8s %9llu %9llu %9llu\n", name, "chain (libfec only)", peer.mb_s,
        "-", "-", static_cast<unsigned long long>(peer.stats.frames_ok),
        static_cast<unsigned long long>(lost(peer.stats)),
        static_cast<unsigned long long>(peer.packets));
    const double rs_fast = run_rs_stage(stream, true, repeat);
    const double rs_peer = run_rs_stage(stream, false, repeat);
    add("%-10s %-24s %10.1f %10.1f %8.2f %9s %9s %9s\n", name, "RS stage only", rs_fast, rs_peer,
        rs_fast / rs_peer, "-", "-", "-");
    if (fast.stats.frames_ok != peer.stats.frames_ok || fast.packets != peer.packets) {
      add("# MISMATCH: fast check and libfec-only decoding disagree on %s\n", name);
    }
  }
  std::fputs(table.c_str(), stdout);
  if (!out_path.empty()) {
    FILE* f = std::fopen(out_path.c_str(), "w");
    if (f == nullptr) {
      std::fprintf(stderr, "cannot write %s: %s\n", out_path.c_str(), std::strerror(errno));
      return 1;
    }
    std::fputs(table.c_str(), f);
    std::fclose(f);
  }
  return 0;
}
