// The link layer as one line of stages (see link_decoder.hpp): CaduSync -> derandomize ->
// Reed-Solomon -> frame check -> PacketExtractor.
#include "aosat/ingest/link_decoder.hpp"

#include <algorithm>
#include <array>

#include "cadu_sync.hpp"
#include "derandomizer.hpp"
#include "frame_decoder.hpp"
#include "packet_extractor.hpp"
#include "reed_solomon.hpp"

namespace aosat::ingest {

struct LinkDecoder::Impl {
  LinkDecoderConfig config;
  DecodeStats stats;
  PacketExtractor extractor;
  CaduSync sync;
  std::array<std::uint8_t, kCodeblockBytes> block{};

  Impl(LinkDecoderConfig cfg, PacketSink sink)
      : config(cfg),
        extractor(stats, cfg.clock, std::move(sink)),
        sync(stats, [this](std::span<const std::uint8_t, kCodeblockBytes> cb, std::uint64_t off) {
          on_codeblock(cb, off);
        }) {}

  void on_codeblock(std::span<const std::uint8_t, kCodeblockBytes> cb, std::uint64_t offset) {
    std::copy(cb.begin(), cb.end(), block.begin());
    derandomize(block);
    const CodeblockResult rs =
        config.rs_fast_clean_check ? rs_decode_codeblock(block) : rs_decode_codeblock_libfec(block);
    if (!rs.ok) {
      ++stats.rejects(RejectCause::kRsUncorrectable);
      return;
    }
    if (rs.clean) {
      ++stats.codeblocks_clean;
    } else {
      ++stats.codeblocks_corrected;
      stats.rs_symbols_corrected += static_cast<std::uint64_t>(rs.symbols_corrected);
    }
    const std::span<const std::uint8_t, kFrameBytes> frame(block.data(), kFrameBytes);
    FrameHeader h;
    switch (check_frame(frame, config.spacecraft_id, h)) {
      case FrameStatus::kOk:
        break;
      case FrameStatus::kCrc:
        ++stats.rejects(RejectCause::kCrc);
        return;
      case FrameStatus::kBadVersion:
        ++stats.rejects(RejectCause::kBadField);
        return;
      case FrameStatus::kForeignSpacecraft:
        ++stats.rejects(RejectCause::kForeignSpacecraft);
        return;
    }
    ++stats.frames_ok;
    ++stats.frames_per_vc[h.vc];
    if (h.is_idle()) {
      ++stats.frames_idle;
      // An idle-data frame on a data VC still counts in that VC's frame count (gap detection).
      if (h.vc == kVcIdle) return;
    }
    extractor.on_frame(h,
                       std::span<const std::uint8_t, kFrameDataBytes>(
                           block.data() + kFramePrimaryHeaderBytes, kFrameDataBytes),
                       offset);
  }
};

LinkDecoder::LinkDecoder(LinkDecoderConfig config, PacketSink sink)
    : impl_(std::make_unique<Impl>(config, std::move(sink))) {}
LinkDecoder::~LinkDecoder() = default;

void LinkDecoder::push(std::span<const std::uint8_t> bytes) {
  impl_->stats.bytes_in += bytes.size();
  impl_->sync.push(bytes);
}

void LinkDecoder::finish() {
  impl_->sync.finish();
  impl_->extractor.finish();
}

const DecodeStats& LinkDecoder::stats() const {
  return impl_->stats;
}

}  // namespace aosat::ingest
