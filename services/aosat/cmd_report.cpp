// `aosat report PASS.h5 --out DIR [--max-images N]`: the static report of a pass product (one
// HTML page with PNG figures, report/include/aosat/report/report.hpp; docs/report.md). Wiring
// only: the report is made by aosat_report.
#include <iostream>
#include <string>

#include "aosat/report/report.hpp"
#include "cli_util.hpp"
#include "commands.hpp"

namespace aosat::cli {
namespace {

constexpr const char* kCmd = "report";

const char* kUsage = R"(usage: aosat report PASS.h5 --out DIR [--max-images N] [--width PX]

Writes the static report of a finished pass product: DIR/index.html and the PNG figures it links
(no server, no script: open the file in a browser, archive or mail the folder). Sections: the
pass summary and streams, the timeline (coverage per stream, events, experiments, anomalies),
losses by cause and over time, the experiments, the anomalies (when `aosat check` has run),
telemetry of every stream and field with units, the reconstructed spin state, camera frames with
grain tracks drawn over them, laser bed profiles, and each twin run against its telemetry with
residuals. Sections the product lacks say so on the page. See docs/report.md.

The report is written into a temporary folder beside DIR and renamed into place, so a failure
leaves nothing half-written. An existing DIR holding an earlier report is replaced; any other
existing DIR is refused.

options:
  --out DIR          the report folder (required)
  --max-images N     camera frames shown per camera: first, last, evenly between (default 3)
  --width PX         chart width in pixels (default 1200)
  -h, --help         this text

exit status: 0 ok, 1 missing / unreadable / incomplete product or unwritable DIR, 2 bad usage
)";

}  // namespace

int cmd_report(int argc, char** argv) {
  Args args(argc, argv);
  std::string path, out;
  report::Options options;
  while (args.more()) {
    const std::string a = args.next();
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return kExitOk;
    } else if (a == "--out") {
      const auto v = args.value();
      if (!v || v->empty()) return usage_error(kCmd, "--out needs a folder");
      out = *v;
    } else if (a == "--max-images") {
      const auto v = args.value();
      const auto n = v ? parse_int(*v) : std::nullopt;
      if (!n || *n < 0 || *n > 1000)
        return usage_error(kCmd, "--max-images needs a number of images from 0 to 1000");
      options.max_images_per_camera = std::size_t(*n);
    } else if (a == "--width") {
      const auto v = args.value();
      const auto w = v ? parse_int(*v) : std::nullopt;
      if (!w || *w < 600 || *w > 4000)
        return usage_error(kCmd, "--width needs a width in pixels from 600 to 4000");
      options.width_px = int(*w);
    } else if (a.size() > 1 && a[0] == '-') {
      return usage_error(kCmd, "unknown option '" + a + "'");
    } else if (path.empty()) {
      path = a;
    } else {
      return usage_error(kCmd, "more than one product given ('" + path + "', '" + a + "')");
    }
  }
  if (path.empty()) return usage_error(kCmd, "no product given");
  if (out.empty()) return usage_error(kCmd, "--out is required");
  try {
    const report::Written w = report::write_report(path, out, options);
    std::cout << "wrote " << w.index_html.string() << ": " << w.figures.size() << " figure(s)";
    if (!w.notes.empty()) std::cout << ", " << w.notes.size() << " note(s) on what is missing";
    std::cout << "\n";
    for (const auto& n : w.notes) std::cout << "  note: " << n << "\n";
    return kExitOk;
  } catch (const std::exception& e) {
    return failure(kCmd, e.what());
  }
}

}  // namespace aosat::cli
