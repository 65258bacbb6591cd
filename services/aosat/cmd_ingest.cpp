// `aosat ingest SOURCE --out PRODUCT.h5 [--catalogue CAT.sqlite] [--raw RAW.cadu]`
// byte source (file, FIFO, tcp://HOST:PORT) -> raw archive -> Receiver (link + application
// layers) -> HDF5 pass product + SQLite catalogue. Bytes go to the raw archive before they are
// decoded, so the archive always holds at least what the product was made from.
#include <toml++/toml.h>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "aosat/common/toml_config.hpp"
#include "aosat/ingest/byte_source.hpp"
#include "aosat/ingest/receiver.hpp"
#include "aosat/products/pass_archiver.hpp"
#include "aosat/products/raw_archive.hpp"
#include "aosat/products/time_format.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::embedded {
extern const char* const telemetry_dictionary_toml;
}

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "ingest";

const char* kUsage = R"(usage: aosat ingest SOURCE --out PRODUCT.h5 [options]

Decodes a CADU byte stream (ICD sections 1-4) into an HDF5 pass product (docs/products.md).
SOURCE is a file or FIFO of CADUs (e.g. a raw archive, to decode a pass again) or
tcp://HOST:PORT of a ground-station front end (or `aosat emulate --tcp PORT`).

options:
  --out FILE            pass product to write (HDF5), required
  --catalogue FILE      SQLite catalogue to record the pass in (created if missing)
  --raw FILE            raw archive: the received bytes, exactly, plus FILE.json
  --pass-id ID          pass identifier (default: from SOURCE.json, else AOSAT-<ERT start>)
  --station NAME        ground station name (default: from SOURCE.json, else "lab")
  --ert-start UTC       UTC of the first byte, YYYY-MM-DDTHH:MM:SS[.f]Z (default: from
                        SOURCE.json for files; the current time for tcp://)
  --bit-rate BPS        link bit rate for reception times (default: SOURCE.json, else 1e6)
  --dictionary FILE     telemetry dictionary (default: the embedded configs/telemetry_dictionary.toml)
  --flush-interval S    seconds between product flushes (default 1)
  --connect-timeout S   how long to retry a refused TCP connection (default 10)
  --quiet               no progress lines on stderr
  -h, --help            this text

While it runs, after every flush, a line on stderr says what the product is guaranteed to hold:
  aosat ingest: written samples=N images=N rejections=N bytes=N
A killed ingest leaves an incomplete product that `aosat info` opens; the raw archive
decodes the pass again.

exit status: 0 done (a noisy stream is not an error: losses are in the product),
             1 unreadable input or output failure, 2 bad usage
)";

struct Options {
  std::string source, out, catalogue, raw, pass_id, station, ert_start, dictionary;
  std::optional<double> bit_rate_bps;
  double flush_interval_s = 1.0;
  double connect_timeout_s = 10.0;
  bool quiet = false;
};

std::int64_t tai_minus_utc_s_of(const std::string& dictionary_text, const std::string& source) {
  // ICD 4: the offset is configuration: [time] tai_minus_utc_s of the dictionary.
  const toml::table t = config::parse(dictionary_text, source);
  if (const auto v = t["time"]["tai_minus_utc_s"].value<double>()) return std::llround(*v);
  return 37;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ingest::SourceError("cannot open dictionary '" + path + "'");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::int64_t now_tai_ns(std::int64_t tai_minus_utc_s) {
  using namespace std::chrono;
  const auto unix_ns = duration_cast<nanoseconds>(system_clock::now().time_since_epoch()).count();
  // 2000-01-01T12:00:00 as a Unix time is 946728000 s.
  return unix_ns - 946'728'000LL * 1'000'000'000LL + tai_minus_utc_s * 1'000'000'000LL;
}

std::string compact_utc(std::int64_t tai_ns, std::int64_t tai_minus_utc_s) {
  // "2026-12-13T12:00:00.000000000Z" -> "20261213T120000"
  const std::string iso = products::tai_ns_to_utc_iso(tai_ns, tai_minus_utc_s);
  std::string out;
  for (char c : iso.substr(0, 19))
    if (c != '-' && c != ':') out += c;
  return out;
}

int parse_options(int argc, char** argv, Options& o, bool& help) {
  Args args(argc, argv);
  while (args.more()) {
    const std::string a = args.next();
    auto need = [&](std::string& dst) {
      auto v = args.value();
      if (!v) return false;
      dst = *v;
      return true;
    };
    if (a == "-h" || a == "--help") {
      help = true;
      return kExitOk;
    } else if (a == "--quiet") {
      o.quiet = true;
    } else if (a == "--out" || a == "--catalogue" || a == "--raw" || a == "--dictionary") {
      std::string& dst = a == "--out"         ? o.out
                         : a == "--catalogue" ? o.catalogue
                         : a == "--raw"       ? o.raw
                                              : o.dictionary;
      if (!need(dst) || dst.empty()) return usage_error(kCmd, a + " needs a file name");
    } else if (a == "--pass-id" || a == "--station" || a == "--ert-start") {
      std::string& dst = a == "--pass-id" ? o.pass_id : a == "--station" ? o.station : o.ert_start;
      if (!need(dst) || dst.empty()) return usage_error(kCmd, a + " needs a value");
    } else if (a == "--bit-rate" || a == "--flush-interval" || a == "--connect-timeout") {
      const auto v = args.value();
      const auto d = v ? parse_double(*v) : std::nullopt;
      if (!d || *d <= 0) return usage_error(kCmd, a + " needs a number > 0");
      if (a == "--bit-rate") o.bit_rate_bps = *d;
      if (a == "--flush-interval") o.flush_interval_s = *d;
      if (a == "--connect-timeout") o.connect_timeout_s = *d;
    } else if (a.size() > 1 && a[0] == '-') {
      return usage_error(kCmd, "unknown option '" + a + "'");
    } else if (o.source.empty()) {
      o.source = a;
    } else {
      return usage_error(kCmd, "more than one source given ('" + o.source + "', '" + a + "')");
    }
  }
  if (o.source.empty())
    return usage_error(kCmd, "no source given (a CADU file or tcp://HOST:PORT)");
  if (o.out.empty()) return usage_error(kCmd, "--out PRODUCT.h5 is required");
  std::error_code ec;
  if (!o.raw.empty() && std::filesystem::weakly_canonical(o.raw, ec) ==
                            std::filesystem::weakly_canonical(o.source, ec))
    return usage_error(kCmd, "--raw '" + o.raw + "' is the source itself");
  return -1;
}

}  // namespace

int cmd_ingest(int argc, char** argv) {
  Options o;
  bool help = false;
  if (const int rc = parse_options(argc, argv, o, help); rc >= 0 || help) {
    if (help) std::cout << kUsage;
    return help ? kExitOk : rc;
  }

  try {
    // Dictionary and the TAI-UTC offset from its [time] table.
    std::string dict_text = embedded::telemetry_dictionary_toml;
    std::string dict_name = "configs/telemetry_dictionary.toml (embedded)";
    if (!o.dictionary.empty()) {
      dict_text = read_text(o.dictionary);
      dict_name = o.dictionary;
    }
    auto dictionary = ingest::TelemetryDictionary::parse(dict_text, dict_name);
    const std::int64_t tai_minus_utc_s = tai_minus_utc_s_of(dict_text, dict_name);

    // Source, and what its sidecar says about it.
    auto source = ingest::open_byte_source(
        o.source, std::chrono::milliseconds(static_cast<long long>(o.connect_timeout_s * 1000)));
    std::string host;
    std::uint16_t port = 0;
    const bool is_tcp = ingest::parse_tcp_address(o.source, host, port);
    std::optional<products::RawArchiveMeta> sidecar;
    if (!is_tcp) sidecar = products::RawArchive::read_meta(o.source);
    std::uint64_t total_bytes = 0;
    if (auto* f = dynamic_cast<ingest::FileSource*>(source.get())) total_bytes = f->size_bytes();

    products::RawArchiveMeta meta;
    meta.source =
        is_tcp ? o.source : (sidecar && !sidecar->source.empty() ? sidecar->source : o.source);
    meta.bit_rate_bps = o.bit_rate_bps.value_or(sidecar ? sidecar->bit_rate_bps : 1.0e6);
    if (!o.ert_start.empty()) {
      try {
        meta.t_start_tai_ns = products::utc_iso_to_tai_ns(o.ert_start, tai_minus_utc_s);
      } catch (const std::invalid_argument& e) {
        return usage_error(kCmd, std::string("--ert-start: ") + e.what());
      }
    } else if (sidecar) {
      meta.t_start_tai_ns = sidecar->t_start_tai_ns;
    } else if (is_tcp) {
      meta.t_start_tai_ns = now_tai_ns(tai_minus_utc_s);
    } else if (!o.quiet) {
      std::cerr << "aosat ingest: no sidecar '"
                << products::RawArchive::meta_path(o.source).string()
                << "': reception times count from the TAI epoch (give --ert-start)\n";
    }
    meta.station = !o.station.empty()
                       ? o.station
                       : (sidecar && !sidecar->station.empty() ? sidecar->station : "lab");
    meta.pass_id = !o.pass_id.empty() ? o.pass_id
                   : (sidecar && !sidecar->pass_id.empty())
                       ? sidecar->pass_id
                       : "AOSAT-" + compact_utc(meta.t_start_tai_ns, tai_minus_utc_s);

    // One archive path (products::PassArchiver): the same as aosat-archiverd's over DDS.
    products::ArchiveTarget target;
    target.product = o.out;
    target.catalogue = o.catalogue;
    target.info = {meta.pass_id, meta.station, std::string("aosat ") + AOSAT_VERSION,
                   products::dictionary_label(o.dictionary), tai_minus_utc_s};
    if (const auto* header = dictionary.image_header()) target.image_header_fields = header->fields;
    target.raw_path = o.raw.empty() ? "" : std::filesystem::absolute(o.raw).string();
    target.start_tai_ns = meta.t_start_tai_ns;
    products::PassArchiver archive(target, dictionary.streams());
    std::optional<products::RawArchive> raw;
    if (!o.raw.empty()) raw.emplace(o.raw, meta);

    ingest::LinkDecoderConfig link_config;
    link_config.clock.t_start_tai_ns = meta.t_start_tai_ns;
    link_config.clock.bit_rate_bps = meta.bit_rate_bps;
    ingest::Receiver receiver(link_config, dictionary, archive.sink());

    const auto flush_every = std::chrono::duration<double>(o.flush_interval_s);
    auto last_flush = std::chrono::steady_clock::now();
    const auto started = last_flush;
    auto report = [&](const products::WrittenCounts& w, std::uint64_t bytes) {
      if (o.quiet) return;
      const double t =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      char pct[32] = "";
      if (total_bytes > 0)
        std::snprintf(pct, sizeof pct, " (%.0f%%)", 100.0 * double(bytes) / double(total_bytes));
      std::fprintf(
          stderr,
          "aosat ingest: written samples=%llu images=%llu rejections=%llu bytes=%llu%s %.1fs\n",
          static_cast<unsigned long long>(w.samples), static_cast<unsigned long long>(w.images),
          static_cast<unsigned long long>(w.rejections_logged),
          static_cast<unsigned long long>(bytes), pct, t);
      std::fflush(stderr);
    };

    std::vector<std::uint8_t> buffer(64 * 1024);
    std::uint64_t bytes = 0;
    for (;;) {
      const std::size_t n = source->read(buffer);
      if (n == 0) break;
      const std::span<const std::uint8_t> chunk(buffer.data(), n);
      if (raw) raw->append(chunk);
      receiver.push(chunk);
      bytes += n;
      if (std::chrono::steady_clock::now() - last_flush >= flush_every) {
        archive.set_stats(receiver.stats());
        if (raw) raw->sync();  // the archive is durable before the product claims more
        report(archive.flush(), bytes);
        last_flush = std::chrono::steady_clock::now();
      }
    }
    receiver.finish();
    const auto stats = receiver.stats();
    archive.set_stats(stats);
    if (raw) raw->sync();
    report(archive.flush(), bytes);
    const products::ArchiveResult result = archive.finish(true);
    const products::ProductSummary& summary = result.summary;
    std::uint64_t rejected = 0;
    for (auto r : stats.rejected) rejected += r;
    std::printf(
        "aosat ingest: pass %s from %s: %llu bytes, %llu frames ok, %llu packets, %llu samples, "
        "%llu images, %llu rejections\n",
        meta.pass_id.c_str(), source->describe().c_str(), static_cast<unsigned long long>(bytes),
        static_cast<unsigned long long>(stats.frames_ok),
        static_cast<unsigned long long>(stats.packets_ok),
        static_cast<unsigned long long>(summary.samples_total()),
        static_cast<unsigned long long>(summary.images), static_cast<unsigned long long>(rejected));
    std::printf("aosat ingest: product %s%s%s\n", o.out.c_str(),
                o.catalogue.empty() ? "" : (", catalogue " + o.catalogue).c_str(),
                o.raw.empty() ? "" : (", raw archive " + o.raw).c_str());
    return kExitOk;
  } catch (const ingest::SourceError& e) {
    return failure(kCmd, e.what());
  } catch (const config::ConfigError& e) {
    return failure(kCmd, e.what());
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
