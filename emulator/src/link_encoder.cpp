// Spacecraft side of the link, written from ../shared/ICD.md sections 1-3 only; it shares no code
// with ingest/src so that the decoder is checked against an independent reading of the standards.
#include "aosat/emulator/link_encoder.hpp"

// fec.h declares C functions without extern "C" guards.
extern "C" {
#include <fec.h>
}

#include <algorithm>
#include <array>
#include <stdexcept>
#include <string>

namespace aosat::emulator {
namespace {

constexpr std::size_t kFrameLen = 1115;                                 // ICD 2: TM transfer frame
constexpr std::size_t kDataFieldLen = 1107;                             // bytes 6..1112
constexpr std::size_t kCodeblockLen = 1275;                             // 5 x 255
constexpr std::size_t kDepth = 5;                                       // RS interleave depth
constexpr std::array<std::uint8_t, 4> kAsm = {0x1A, 0xCF, 0xFC, 0x1D};  // CCSDS 131.0-B 9.3
constexpr std::uint16_t kIdleApid = 0x7FF;
constexpr std::size_t kMinIdlePacket = 7;  // 6-byte header + 1 data byte (length field 0)

// CRC-16-CCITT, poly 0x1021, init 0xFFFF, no reflection, no final XOR (ICD 2, 132.0-B 4.1.6).
// Bitwise on purpose: the decoder's table-driven CRC is checked against this independent form.
std::uint16_t crc16_bitwise(const std::uint8_t* p, std::size_t n) {
  std::uint16_t crc = 0xFFFF;
  for (std::size_t i = 0; i < n; ++i) {
    crc ^= static_cast<std::uint16_t>(p[i] << 8);
    for (int b = 0; b < 8; ++b) {
      crc = (crc & 0x8000) ? static_cast<std::uint16_t>((crc << 1) ^ 0x1021)
                           : static_cast<std::uint16_t>(crc << 1);
    }
  }
  return crc;
}

// CCSDS 131.0-B 10.4 pseudo-randomizer, h(x) = x^8 + x^7 + x^5 + x^3 + 1, all ones at the first
// bit after the ASM (libfec has none). Fibonacci form: the output is stage 0, feedback taps at
// stages 0, 3, 5, 7.
std::array<std::uint8_t, kCodeblockLen> make_randomizer() {
  std::array<std::uint8_t, kCodeblockLen> seq{};
  std::array<std::uint8_t, 8> stage;
  stage.fill(1);
  for (auto& byte : seq) {
    std::uint8_t v = 0;
    for (int b = 0; b < 8; ++b) {
      const std::uint8_t out = stage[0];
      const std::uint8_t fb = stage[0] ^ stage[3] ^ stage[5] ^ stage[7];
      std::rotate(stage.begin(), stage.begin() + 1, stage.end());
      stage[7] = fb;
      v = static_cast<std::uint8_t>((v << 1) | out);
    }
    byte = v;
  }
  return seq;
}

const std::array<std::uint8_t, kCodeblockLen>& randomizer() {
  static const auto seq = make_randomizer();
  return seq;
}

struct VcQueue {
  std::deque<std::uint8_t> bytes;    // packet byte stream not yet framed
  std::deque<std::uint64_t> starts;  // stream offsets of packet headers still in `bytes`
  std::uint64_t head_offset = 0;     // stream offset of bytes.front()
  std::uint8_t frame_count = 0;      // VC frame count, mod 256
};

}  // namespace

struct LinkEncoder::Impl {
  std::uint16_t scid;
  std::uint8_t mc_count = 0;
  std::array<VcQueue, 8> vcs{};
  std::uint16_t idle_seq = 0;

  void queue(std::uint8_t vc, std::span<const std::uint8_t> packet) {
    auto& q = vcs[vc];
    q.starts.push_back(q.head_offset + q.bytes.size());
    q.bytes.insert(q.bytes.end(), packet.begin(), packet.end());
  }

  // Idle packet (ICD 3: APID 0x7FF, secondary header flag 0), total length total_bytes >= 7.
  void queue_idle(std::uint8_t vc, std::size_t total_bytes) {
    std::vector<std::uint8_t> p(total_bytes, 0x00);
    const std::uint16_t data_len = static_cast<std::uint16_t>(total_bytes - 6 - 1);
    p[0] = static_cast<std::uint8_t>(kIdleApid >> 8);  // version 000, type 0, sec hdr 0
    p[1] = static_cast<std::uint8_t>(kIdleApid & 0xFF);
    p[2] = static_cast<std::uint8_t>(0xC0 | ((idle_seq >> 8) & 0x3F));  // unsegmented
    p[3] = static_cast<std::uint8_t>(idle_seq & 0xFF);
    p[4] = static_cast<std::uint8_t>(data_len >> 8);
    p[5] = static_cast<std::uint8_t>(data_len & 0xFF);
    idle_seq = static_cast<std::uint16_t>((idle_seq + 1) % 16384);
    queue(vc, p);
  }

  std::vector<std::uint8_t> frame(std::uint8_t vc) {
    std::vector<std::uint8_t> f(kFrameLen, 0);
    std::uint16_t fhp = 0x7FF;
    if (vc == 7) {
      fhp = 0x7FE;  // idle frame (ICD 2); its data field content is unspecified
      std::fill(f.begin() + 6, f.begin() + 6 + kDataFieldLen, std::uint8_t{0x55});
    } else {
      auto& q = vcs[vc];
      std::size_t pos = 0;
      while (pos < kDataFieldLen) {
        if (q.bytes.empty()) {
          // Queue ran short inside a frame: fill with one idle packet; if fewer than 7 bytes
          // remain, the idle packet continues into this VC's next frame.
          queue_idle(vc, std::max(kDataFieldLen - pos, kMinIdlePacket));
        }
        const std::size_t n = std::min(kDataFieldLen - pos, q.bytes.size());
        if (fhp == 0x7FF && !q.starts.empty() && q.starts.front() < q.head_offset + n) {
          fhp = static_cast<std::uint16_t>(pos + (q.starts.front() - q.head_offset));
        }
        std::copy_n(q.bytes.begin(), n, f.begin() + 6 + static_cast<std::ptrdiff_t>(pos));
        q.bytes.erase(q.bytes.begin(), q.bytes.begin() + static_cast<std::ptrdiff_t>(n));
        q.head_offset += n;
        while (!q.starts.empty() && q.starts.front() < q.head_offset) q.starts.pop_front();
        pos += n;
      }
    }
    // Primary header, CCSDS 132.0-B 4.1.2 / ICD 2: version 00, SCID, VCID, OCF flag 0.
    const std::uint16_t id = static_cast<std::uint16_t>((scid & 0x3FF) << 4 | (vc & 0x7) << 1);
    f[0] = static_cast<std::uint8_t>(id >> 8);
    f[1] = static_cast<std::uint8_t>(id & 0xFF);
    f[2] = mc_count++;
    f[3] = vcs[vc].frame_count++;
    // Data field status: sec header 0, synch 0, order 0, segment length id 11, FHP.
    const std::uint16_t status = static_cast<std::uint16_t>(0b11 << 11 | (fhp & 0x7FF));
    f[4] = static_cast<std::uint8_t>(status >> 8);
    f[5] = static_cast<std::uint8_t>(status & 0xFF);
    const std::uint16_t crc = crc16_bitwise(f.data(), kFrameLen - 2);
    f[kFrameLen - 2] = static_cast<std::uint8_t>(crc >> 8);
    f[kFrameLen - 1] = static_cast<std::uint8_t>(crc & 0xFF);
    return f;
  }
};

LinkEncoder::LinkEncoder(std::uint16_t spacecraft_id) : impl_(std::make_unique<Impl>()) {
  if (spacecraft_id > 0x3FF) {
    throw std::invalid_argument("LinkEncoder: spacecraft id " + std::to_string(spacecraft_id) +
                                " does not fit the 10-bit SCID field");
  }
  impl_->scid = spacecraft_id;
}
LinkEncoder::~LinkEncoder() = default;

void LinkEncoder::queue_packet(std::uint8_t vc, std::span<const std::uint8_t> packet) {
  if (vc > 6) {
    throw std::invalid_argument("LinkEncoder::queue_packet: VC " + std::to_string(vc) +
                                " is not a data VC (0..6)");
  }
  if (packet.size() < 7) {
    throw std::invalid_argument(
        "LinkEncoder::queue_packet: a space packet has at least 7 bytes, got " +
        std::to_string(packet.size()));
  }
  impl_->queue(vc, packet);
}

std::size_t LinkEncoder::pending_bytes(std::uint8_t vc) const {
  return vc < 8 ? impl_->vcs[vc].bytes.size() : 0;
}

std::vector<std::uint8_t> LinkEncoder::build_frame(std::uint8_t vc) {
  if (vc > 7) {
    throw std::invalid_argument("LinkEncoder::build_frame: VC " + std::to_string(vc) +
                                " out of range 0..7");
  }
  return impl_->frame(vc);
}

void LinkEncoder::emit_frame(std::uint8_t vc, std::vector<std::uint8_t>& out) {
  encode_cadu(build_frame(vc), out);
}

void LinkEncoder::encode_cadu(std::span<const std::uint8_t> frame, std::vector<std::uint8_t>& out) {
  if (frame.size() != kFrameLen) {
    throw std::invalid_argument("LinkEncoder::encode_cadu: frame has " +
                                std::to_string(frame.size()) + " bytes, expected 1115");
  }
  std::array<std::uint8_t, kCodeblockLen> block{};
  std::copy(frame.begin(), frame.end(), block.begin());
  // RS(255,223) interleave 5 (131.0-B 4.3): codeblock symbol k belongs to codeword k mod 5.
  for (std::size_t j = 0; j < kDepth; ++j) {
    std::array<unsigned char, 255> cw{};
    for (std::size_t i = 0; i < 223; ++i) cw[i] = frame[j + kDepth * i];
    encode_rs_ccsds(cw.data(), cw.data() + 223, 0);  // dual basis, as the ICD requires
    for (std::size_t i = 0; i < 32; ++i) block[kFrameLen + kDepth * i + j] = cw[223 + i];
  }
  const auto& pn = randomizer();
  for (std::size_t k = 0; k < kCodeblockLen; ++k) block[k] ^= pn[k];
  out.insert(out.end(), kAsm.begin(), kAsm.end());
  out.insert(out.end(), block.begin(), block.end());
}

}  // namespace aosat::emulator
