// Writes the fuzz seed corpus (tests/fuzz/corpus/) from the emulator's encoder: a few valid
// CADUs for fuzz_link_chain (clean, with garbage and a slip, idle), and the same frames without
// coding for fuzz_frame_chain. Run once; the output is committed (a few KB).
// Usage: make_seed_corpus <corpus-dir>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <vector>

#include "aosat/emulator/link_encoder.hpp"

namespace fs = std::filesystem;
using aosat::emulator::LinkEncoder;

namespace {

// A telemetry packet per ICD 3 (secondary header flag 1, SCLK 6 bytes) with given payload.
std::vector<std::uint8_t> packet(std::uint16_t apid, std::uint16_t seq,
                                 const std::vector<std::uint8_t>& app_data) {
  std::vector<std::uint8_t> p = {static_cast<std::uint8_t>(0x08 | (apid >> 8)),
                                 static_cast<std::uint8_t>(apid & 0xFF),
                                 static_cast<std::uint8_t>(0xC0 | ((seq >> 8) & 0x3F)),
                                 static_cast<std::uint8_t>(seq & 0xFF),
                                 0,
                                 0,
                                 0x00,
                                 0x00,
                                 0x10,
                                 0x00,
                                 0x80,
                                 0x00};  // SCLK 4096.5 s
  p.insert(p.end(), app_data.begin(), app_data.end());
  const std::size_t len = p.size() - 7;
  p[4] = static_cast<std::uint8_t>(len >> 8);
  p[5] = static_cast<std::uint8_t>(len & 0xFF);
  return p;
}

void write(const fs::path& f, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(f, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <corpus-dir>\n", argv[0]);
    return 2;
  }
  const fs::path dir = argv[1];
  fs::create_directories(dir / "fuzz_link_chain");
  fs::create_directories(dir / "fuzz_frame_chain");
  LinkEncoder enc;
  // HK-like (mode, experiment id, floats as raw bytes), an EVENT (SPIN_CMD 1.5 rpm), and a
  // TIMECORR packet; exact field values do not matter to the fuzzer, only the shapes.
  std::vector<std::uint8_t> hk(1 + 2 + 4 * 12 + 4 + 2, 0);
  hk[0] = 2;
  enc.queue_packet(0, packet(0x010, 1, hk));
  enc.queue_packet(0, packet(0x050, 2, {7, 0x3F, 0xC0, 0x00, 0x00}));
  std::vector<std::uint8_t> tc(8 + 4 + 2, 0);
  tc[3] = 1;
  enc.queue_packet(0, packet(0x070, 3, tc));
  std::vector<std::uint8_t> big(1500, 0x11);  // spans two frames
  enc.queue_packet(2, packet(0x022, 4, big));
  std::vector<std::vector<std::uint8_t>> frames = {enc.build_frame(0), enc.build_frame(2),
                                                   enc.build_frame(2), enc.build_frame(7)};
  std::vector<std::uint8_t> cadus;
  for (const auto& f : frames) LinkEncoder::encode_cadu(f, cadus);
  // fuzz_link_chain reads its first byte as the chunk-size selector.
  cadus.insert(cadus.begin(), std::uint8_t{7});
  write(dir / "fuzz_link_chain" / "four_cadus.bin", cadus);
  // Garbage before, and a 3-byte deletion in the second CADU.
  std::vector<std::uint8_t> slipped(37, 0x5A);
  slipped[0] = 200;
  slipped.insert(slipped.end(), cadus.begin() + 1, cadus.end());
  slipped.erase(slipped.begin() + 37 + 1279 + 500, slipped.begin() + 37 + 1279 + 503);
  write(dir / "fuzz_link_chain" / "garbage_and_slip.bin", slipped);
  std::vector<std::uint8_t> fr;
  for (const auto& f : frames) fr.insert(fr.end(), f.begin(), f.end());
  write(dir / "fuzz_frame_chain" / "four_frames.bin", fr);
  write(dir / "fuzz_frame_chain" / "hk_frame.bin", frames[0]);
  return 0;
}
