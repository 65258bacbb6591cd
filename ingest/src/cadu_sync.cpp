#include "cadu_sync.hpp"

#include <algorithm>
#include <bit>
#include <cstring>

namespace aosat::ingest {
namespace {

constexpr std::uint8_t kAsm0 = static_cast<std::uint8_t>(kAttachedSyncMarker >> 24);
// Bytes before the oldest still-needed offset are dropped once this many accumulate.
constexpr std::size_t kCompactBytes = 1 << 16;

inline std::uint32_t load_be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}

}  // namespace

CaduSync::CaduSync(DecodeStats& stats, CodeblockFn on_codeblock)
    : stats_(stats), on_codeblock_(std::move(on_codeblock)) {}

void CaduSync::push(std::span<const std::uint8_t> bytes) {
  buf_.insert(buf_.end(), bytes.begin(), bytes.end());
  run();
  // Keep only what a later step may still read (a failed CADU may be re-scanned).
  const std::uint64_t keep = locked_ ? last_asm_ + 1 : search_from_;
  const std::uint64_t drop = std::min<std::uint64_t>(keep, end()) - buf_start_;
  if (drop >= kCompactBytes || drop == buf_.size()) {
    buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(drop));
    buf_start_ += drop;
  }
}

void CaduSync::deliver(std::uint64_t q) {
  if (q > covered_end_) {
    stats_.bytes_skipped += q - covered_end_;
    // Garbage before the very first CADU is an acquisition, counted as one sync loss too.
    if (!ever_locked_) ++stats_.rejects(RejectCause::kLostSync);
  }
  covered_end_ = std::max(covered_end_, q + kCaduBytes);
  ++stats_.cadus_synced;
  locked_ = true;
  ever_locked_ = true;
  last_asm_ = q;
  expected_ = q + kCaduBytes;
  on_codeblock_(std::span<const std::uint8_t, kCodeblockBytes>(at(q + kAsmBytes), kCodeblockBytes),
                q);
}

void CaduSync::run() {
  for (;;) {
    if (locked_) {
      if (expected_ + kCaduBytes > end()) return;
      const int bit_errors = std::popcount(load_be32(at(expected_)) ^ kAttachedSyncMarker);
      if (bit_errors <= kFlywheelMaxAsmBitErrors) {
        deliver(expected_);
        continue;
      }
      locked_ = false;
      ++stats_.rejects(RejectCause::kLostSync);
      search_from_ = last_asm_ + 1;
      continue;
    }
    // Search for an exact ASM from search_from_: memchr for its first byte, then compare.
    bool found = false;
    std::uint64_t q = search_from_;
    while (q + kAsmBytes <= end()) {
      const void* hit = std::memchr(at(q), kAsm0, static_cast<std::size_t>(end() - q - 3));
      if (hit == nullptr) {
        q = end() - 3;
        break;
      }
      q = buf_start_ +
          static_cast<std::uint64_t>(static_cast<const std::uint8_t*>(hit) - buf_.data());
      if (load_be32(at(q)) == kAttachedSyncMarker) {
        found = true;
        break;
      }
      ++q;
    }
    search_from_ = std::max(search_from_, q);
    if (!found || q + kCaduBytes > end()) return;
    deliver(q);
  }
}

void CaduSync::finish() {
  if (end() > covered_end_) stats_.bytes_skipped += end() - covered_end_;
  covered_end_ = end();
  buf_.clear();
  buf_start_ = covered_end_;
  locked_ = false;
  search_from_ = covered_end_;
}

}  // namespace aosat::ingest
