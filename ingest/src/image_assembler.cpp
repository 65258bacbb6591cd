#include "image_assembler.hpp"

#include <algorithm>

#include "aosat/ingest/telemetry_decoder.hpp"

namespace aosat::ingest {

namespace {
std::string image_name(const DecodedImage& im) {
  return "image " + std::to_string(im.image_no);
}
// The header fields that decide where an image goes and how its bytes are read (the product has
// a table per camera 0..3; encoding, size and byte count frame the bytes).
bool is_structural_image_field(const std::string& name) {
  return name == "camera" || name == "encoding" || name == "width" || name == "height" ||
         name == "total_bytes";
}
}  // namespace

ImageAssembler::Result ImageAssembler::push(const PacketDef& def, const SpacePacket& packet,
                                            const std::uint8_t* data, std::size_t size,
                                            std::uint64_t sclk, std::uint64_t segment_hash,
                                            const Provenance& from) {
  Result r;
  State& st = states_[def.apid];
  const std::uint8_t flags = packet.sequence_flags();
  const std::uint16_t seq = packet.sequence_count();
  const std::uint8_t* body = data + kPacketSecondaryHeaderBytes;
  const std::size_t body_size = size - kPacketSecondaryHeaderBytes;
  auto discard = [&](RejectCause cause, std::string what, bool last) {
    r.rejects.push_back({cause, std::move(what)});
    st.mode = last ? Mode::kIdle : Mode::kDiscarding;
  };
  auto complete = [&]() {
    st.mode = Mode::kIdle;
    if (st.image.bytes.size() != st.total_bytes) {
      r.rejects.push_back({RejectCause::kBadLength, image_name(st.image) + ": segments carry " +
                                                        std::to_string(st.image.bytes.size()) +
                                                        " bytes, total_bytes " +
                                                        std::to_string(st.total_bytes)});
      return;
    }
    r.image = std::move(st.image);
    r.content_hash = st.hash;
    r.segments = st.segments;
  };

  if (flags == kSeqFirst || flags == kSeqUnsegmented) {
    if (st.mode == Mode::kAssembling) {
      r.rejects.push_back({RejectCause::kBadLength,
                           image_name(st.image) + " discarded: a new first segment arrived before "
                                                  "its last segment"});
    }
    st = State{};
    // First-segment header, as the dictionary declares it.
    std::vector<FieldValue> hdr;
    std::size_t pos = 0;
    bool out_of_range = false;
    for (const auto& f : def.fields) {
      const std::size_t w = scalar_width(f.type);
      if (pos + w > body_size) {
        discard(RejectCause::kBadLength, "first segment ends inside header field '" + f.name + "'",
                flags == kSeqUnsegmented);
        return r;
      }
      FieldValue v = read_value(f.type, body + pos);
      pos += w;
      if (!in_range(f, v)) {
        // Only what places, sizes or decodes the image rejects it (issue 20: a value outside the
        // dictionary's range is kept and flagged); the rest (illumination) is kept, flagged.
        if (is_structural_image_field(f.name)) {
          discard(RejectCause::kBadField, describe_range(f, v), flags == kSeqUnsegmented);
          return r;
        }
        out_of_range = true;
      }
      hdr.push_back(v);
    }
    DecodedImage& im = st.image;
    for (std::size_t i = 0; i < def.fields.size(); ++i) {
      const std::string& n = def.fields[i].name;
      const std::uint64_t v = as_u64(hdr[i]);
      if (n == "camera")
        im.camera = static_cast<std::uint8_t>(v);
      else if (n == "image_no")
        im.image_no = static_cast<std::uint32_t>(v);
      else if (n == "exposure_us")
        im.exposure_us = static_cast<std::uint32_t>(v);
      else if (n == "illumination")
        im.illumination = static_cast<std::uint8_t>(v);
      else if (n == "encoding")
        im.encoding = static_cast<std::uint8_t>(v);
      else if (n == "width")
        im.width = static_cast<std::uint16_t>(v);
      else if (n == "height")
        im.height = static_cast<std::uint16_t>(v);
      else if (n == "total_bytes")
        st.total_bytes = static_cast<std::uint32_t>(v);
    }
    im.sclk_ticks = sclk;
    im.from = from;
    im.out_of_range = out_of_range;
    const std::size_t image_bytes = body_size - pos;
    if (im.encoding == 0 &&
        std::uint64_t{st.total_bytes} != std::uint64_t{im.width} * std::uint64_t{im.height}) {
      discard(RejectCause::kBadLength,
              image_name(im) + ": raw image total_bytes " + std::to_string(st.total_bytes) +
                  " != width x height " + std::to_string(im.width) + " x " +
                  std::to_string(im.height),
              flags == kSeqUnsegmented);
      return r;
    }
    if (image_bytes > def.max_segment_bytes || image_bytes > st.total_bytes) {
      discard(RejectCause::kBadLength,
              image_name(im) + ": first segment carries " + std::to_string(image_bytes) +
                  " image bytes (max " + std::to_string(def.max_segment_bytes) + ", total " +
                  std::to_string(st.total_bytes) + ")",
              flags == kSeqUnsegmented);
      return r;
    }
    // Reserve no more than a raw 640 x 480 frame up front: total_bytes comes from the link.
    im.bytes.reserve(std::min<std::size_t>(st.total_bytes, 640 * 480));
    im.bytes.assign(body + pos, body + body_size);
    st.mode = Mode::kAssembling;
    st.hash = segment_hash;
    st.segments = 1;
    st.next_sequence = static_cast<std::uint16_t>((seq + 1) % kSequenceCountModulo);
    if (flags == kSeqUnsegmented) complete();
    return r;
  }

  // Continuation or last segment.
  const bool last = flags == kSeqLast;
  if (st.mode == Mode::kIdle) {
    discard(RejectCause::kBadLength, "image segment without its first segment", last);
    return r;
  }
  if (st.mode == Mode::kDiscarding) {  // rest of an image already counted as rejected
    if (last) st.mode = Mode::kIdle;
    return r;
  }
  if (seq != st.next_sequence) {
    discard(RejectCause::kBadLength,
            image_name(st.image) + " discarded: sequence gap (expected " +
                std::to_string(st.next_sequence) + ", got " + std::to_string(seq) + ")",
            last);
    return r;
  }
  if (sclk != st.image.sclk_ticks) {
    discard(RejectCause::kBadField,
            image_name(st.image) + " discarded: segment SCLK differs from the first segment's",
            last);
    return r;
  }
  if (body_size > def.max_segment_bytes || st.image.bytes.size() + body_size > st.total_bytes) {
    discard(RejectCause::kBadLength,
            image_name(st.image) + " discarded: segment of " + std::to_string(body_size) +
                " bytes overruns total_bytes " + std::to_string(st.total_bytes) + " or the " +
                std::to_string(def.max_segment_bytes) + "-byte segment limit",
            last);
    return r;
  }
  st.image.bytes.insert(st.image.bytes.end(), body, body + body_size);
  st.hash = DuplicateFilter::hash({data, size}, st.hash);
  ++st.segments;
  st.next_sequence = static_cast<std::uint16_t>((seq + 1) % kSequenceCountModulo);
  if (last) complete();
  return r;
}

std::vector<ImageAssembler::Reject> ImageAssembler::finish() {
  std::vector<Reject> out;
  for (auto& [apid, st] : states_) {
    if (st.mode == Mode::kAssembling) {
      out.push_back({RejectCause::kBadLength, image_name(st.image) + " incomplete (" +
                                                  std::to_string(st.image.bytes.size()) + " of " +
                                                  std::to_string(st.total_bytes) + " bytes)"});
    }
    st = State{};
  }
  return out;
}

}  // namespace aosat::ingest
