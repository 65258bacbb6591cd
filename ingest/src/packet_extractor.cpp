#include "packet_extractor.hpp"

namespace aosat::ingest {
namespace {

inline std::size_t packet_total_bytes(const std::uint8_t* h) {
  return kPacketPrimaryHeaderBytes + ((std::size_t{h[4]} << 8) | h[5]) + 1;
}
inline bool packet_version_ok(const std::uint8_t* h) {
  return (h[0] >> 5) == 0;
}

}  // namespace

PacketExtractor::PacketExtractor(DecodeStats& stats, LinkClock clock, PacketSink sink)
    : stats_(stats), clock_(clock), sink_(std::move(sink)) {}

std::size_t PacketExtractor::take(VcState& s, const std::uint8_t* p, std::size_t n) const {
  std::size_t used = 0;
  if (s.partial.size() < kPacketPrimaryHeaderBytes) {
    used = std::min(n, kPacketPrimaryHeaderBytes - s.partial.size());
    s.partial.insert(s.partial.end(), p, p + used);
    if (s.partial.size() < kPacketPrimaryHeaderBytes) return used;
  }
  const std::size_t need = packet_total_bytes(s.partial.data()) - s.partial.size();
  const std::size_t more = std::min(need, n - used);
  s.partial.insert(s.partial.end(), p + used, p + used + more);
  return used + more;
}

bool PacketExtractor::complete(const VcState& s) const {
  return s.partial.size() >= kPacketPrimaryHeaderBytes &&
         s.partial.size() == packet_total_bytes(s.partial.data());
}

void PacketExtractor::emit(std::uint8_t vc, std::uint64_t offset, const std::uint8_t* p,
                           std::size_t n) {
  out_.vc = vc;
  out_.stream_offset = offset;
  out_.t_ert_ns = clock_.ert_ns(offset);
  out_.bytes.assign(p, p + n);
  if (out_.apid() == kIdleApid) ++stats_.packets_idle;
  if (sink_) sink_(out_);
}

void PacketExtractor::reject(VcState& s, RejectCause cause) {
  ++stats_.rejects(cause);
  s.partial.clear();
  s.assembling = false;
  s.in_sync = false;
}

void PacketExtractor::on_frame(const FrameHeader& h,
                               std::span<const std::uint8_t, kFrameDataBytes> data,
                               std::uint64_t cadu_offset) {
  VcState& s = vcs_[h.vc & 7];
  if (s.have_count) {
    const auto expect = static_cast<std::uint8_t>(s.last_count + 1);
    if (h.vc_count != expect) {
      stats_.frames_lost_in_gaps += static_cast<std::uint8_t>(h.vc_count - expect);
      ++stats_.rejects(RejectCause::kFrameGap);
      s.partial.clear();
      s.assembling = false;
      s.in_sync = false;
    }
  }
  s.have_count = true;
  s.last_count = h.vc_count;

  const std::uint8_t* d = data.data();
  const std::uint16_t fhp = h.first_header_pointer;
  // Only idle data (132.0-B 4.1.2.7.5): it takes part in the VC count, carries no packet bytes.
  if (fhp == kFhpIdleFrame) return;
  if (fhp == kFhpNoPacketStart) {
    if (!s.assembling) return;  // middle of a packet whose start was lost: nothing to count
    const std::size_t used = take(s, d, kFrameDataBytes);
    if (complete(s)) {
      if (used == kFrameDataBytes) {
        emit(h.vc, s.first_offset, s.partial.data(), s.partial.size());
        s.partial.clear();
        s.assembling = false;
      } else {
        reject(s, RejectCause::kBadLength);  // ends where the FHP says no packet starts
      }
    }
    return;
  }
  if (fhp >= kFrameDataBytes) {
    // Past the data field: the packet zone cannot be followed.
    reject(s, RejectCause::kBadLength);
    return;
  }
  if (s.assembling) {
    const std::size_t used = take(s, d, fhp);
    if (complete(s) && used == fhp) {
      emit(h.vc, s.first_offset, s.partial.data(), s.partial.size());
      s.partial.clear();
      s.assembling = false;
    } else {
      reject(s, RejectCause::kBadLength);
    }
  } else if (fhp > 0 && s.in_sync) {
    ++stats_.rejects(RejectCause::kBadLength);  // bytes before the FHP that no packet claims
  }
  s.in_sync = true;

  std::size_t p = fhp;
  while (p < kFrameDataBytes) {
    const std::size_t left = kFrameDataBytes - p;
    if (left >= kPacketPrimaryHeaderBytes) {
      if (!packet_version_ok(d + p)) {
        reject(s, RejectCause::kBadField);
        return;
      }
      const std::size_t total = packet_total_bytes(d + p);
      if (total <= left) {
        emit(h.vc, cadu_offset, d + p, total);
        p += total;
        continue;
      }
    } else if ((d[p] >> 5) != 0) {
      reject(s, RejectCause::kBadField);
      return;
    }
    // The packet continues in this VC's next frame(s).
    s.assembling = true;
    s.first_offset = cadu_offset;
    s.partial.assign(d + p, d + kFrameDataBytes);
    break;
  }
}

void PacketExtractor::finish() {
  for (VcState& s : vcs_) {
    if (s.assembling) reject(s, RejectCause::kBadLength);
    s = VcState{};
  }
}

}  // namespace aosat::ingest
