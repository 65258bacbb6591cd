#include "aosat/emulator/fault_injection.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace aosat::emulator {
namespace {
constexpr std::size_t kCadu = 1279;
constexpr std::size_t kAsmLen = 4;
constexpr std::size_t kBlock = 1275;
constexpr std::size_t kDepth = 5;
}  // namespace

std::size_t FaultReport::count_beyond_rs() const {
  return static_cast<std::size_t>(
      std::count_if(cadus.begin(), cadus.end(), [](const CaduFate& f) { return f.beyond_rs(); }));
}
std::size_t FaultReport::count_dropped() const {
  return static_cast<std::size_t>(
      std::count_if(cadus.begin(), cadus.end(), [](const CaduFate& f) { return f.dropped; }));
}
std::size_t FaultReport::count_slipped() const {
  return static_cast<std::size_t>(
      std::count_if(cadus.begin(), cadus.end(), [](const CaduFate& f) { return f.slipped; }));
}

FaultInjector::FaultInjector(FaultConfig config) : config_(config), rng_(config.seed) {
  auto check_p = [](double p, const char* name) {
    if (!(p >= 0.0 && p <= 1.0)) {
      throw std::invalid_argument(std::string("FaultConfig.") + name + " = " + std::to_string(p) +
                                  " is not a probability in [0, 1]");
    }
  };
  check_p(config.bit_error_rate, "bit_error_rate");
  check_p(config.burst_probability, "burst_probability");
  check_p(config.drop_probability, "drop_probability");
  check_p(config.slip_probability, "slip_probability");
  check_p(config.garbage_probability, "garbage_probability");
  if (config.burst_length_bytes > kBlock) {
    throw std::invalid_argument("FaultConfig.burst_length_bytes exceeds the 1275-byte codeblock");
  }
  if (config.max_slip_bytes < 1 || config.max_slip_bytes > 64) {
    throw std::invalid_argument("FaultConfig.max_slip_bytes must be in 1..64");
  }
  if (config.max_garbage_bytes < 1) {
    throw std::invalid_argument("FaultConfig.max_garbage_bytes must be at least 1");
  }
}

std::vector<std::uint8_t> FaultInjector::apply(std::span<const std::uint8_t> cadus,
                                               FaultReport& report) {
  if (cadus.size() % kCadu != 0) {
    throw std::invalid_argument("FaultInjector::apply: " + std::to_string(cadus.size()) +
                                " bytes is not a whole number of 1279-byte CADUs");
  }
  const std::size_t n = cadus.size() / kCadu;
  report = FaultReport{};
  report.cadus.resize(n);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::uniform_int_distribution<int> byte_dist(0, 255);
  std::uniform_int_distribution<int> nonzero(1, 255);

  std::vector<std::uint8_t> out;
  out.reserve(cadus.size() + cadus.size() / 8);
  for (std::size_t c = 0; c < n; ++c) {
    CaduFate& fate = report.cadus[c];
    if (config_.garbage_probability > 0 && u01(rng_) < config_.garbage_probability) {
      std::uniform_int_distribution<std::size_t> len(1, config_.max_garbage_bytes);
      fate.garbage_before = len(rng_);
      for (std::size_t i = 0; i < fate.garbage_before; ++i) {
        out.push_back(static_cast<std::uint8_t>(byte_dist(rng_)));
      }
      report.garbage_bytes += fate.garbage_before;
    }
    if (config_.drop_probability > 0 && u01(rng_) < config_.drop_probability) {
      fate.dropped = true;
      continue;
    }
    std::vector<std::uint8_t> cadu(cadus.begin() + static_cast<std::ptrdiff_t>(c * kCadu),
                                   cadus.begin() + static_cast<std::ptrdiff_t>((c + 1) * kCadu));
    if (config_.burst_probability > 0 && config_.burst_length_bytes > 0 &&
        u01(rng_) < config_.burst_probability) {
      std::uniform_int_distribution<std::size_t> start(0, kBlock - config_.burst_length_bytes);
      const std::size_t s = kAsmLen + start(rng_);
      for (std::size_t i = 0; i < config_.burst_length_bytes; ++i) {
        cadu[s + i] ^= static_cast<std::uint8_t>(nonzero(rng_));
      }
    }
    if (config_.slip_probability > 0 && u01(rng_) < config_.slip_probability) {
      fate.slipped = true;
      std::uniform_int_distribution<std::size_t> len(1, config_.max_slip_bytes);
      std::uniform_int_distribution<std::size_t> where(kAsmLen, kCadu - config_.max_slip_bytes);
      const std::size_t k = len(rng_);
      const auto at = cadu.begin() + static_cast<std::ptrdiff_t>(where(rng_));
      if (u01(rng_) < 0.5) {
        std::vector<std::uint8_t> extra(k);
        for (auto& b : extra) b = static_cast<std::uint8_t>(byte_dist(rng_));
        cadu.insert(at, extra.begin(), extra.end());
      } else {
        cadu.erase(at, at + static_cast<std::ptrdiff_t>(k));
      }
    }
    fate.out_offset = out.size();
    out.insert(out.end(), cadu.begin(), cadu.end());
  }

  // Random bit errors over the whole damaged stream (garbage included): geometric gaps between
  // flipped bits, so the cost is proportional to the number of errors, not of bits.
  if (config_.bit_error_rate > 0) {
    std::geometric_distribution<std::uint64_t> gap(config_.bit_error_rate);
    const std::uint64_t bits = std::uint64_t{out.size()} * 8;
    for (std::uint64_t b = gap(rng_); b < bits; b += 1 + gap(rng_)) {
      out[b / 8] ^= static_cast<std::uint8_t>(0x80u >> (b % 8));
      ++report.bits_flipped;
    }
  }
  if (config_.truncate_to_bytes && *config_.truncate_to_bytes < out.size()) {
    out.resize(*config_.truncate_to_bytes);
  }

  // Measure the damage where a receiver locked on this CADU's ASM reads it: 1275 bytes after it.
  for (std::size_t c = 0; c < n; ++c) {
    CaduFate& fate = report.cadus[c];
    if (fate.dropped) continue;
    const std::uint8_t* orig = cadus.data() + c * kCadu;
    if (fate.out_offset + kCadu > out.size()) {
      fate.truncated = true;
      continue;
    }
    const std::uint8_t* got = out.data() + fate.out_offset;
    for (std::size_t i = 0; i < kAsmLen; ++i) {
      fate.asm_bit_errors += __builtin_popcount(static_cast<unsigned>(orig[i] ^ got[i]));
    }
    for (std::size_t k = 0; k < kBlock; ++k) {
      if (orig[kAsmLen + k] != got[kAsmLen + k]) ++fate.symbol_errors[k % kDepth];
    }
  }
  return out;
}

}  // namespace aosat::emulator
