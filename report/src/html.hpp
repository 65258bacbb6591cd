// The page of the static report as it is built: plain HTML 5 with inline CSS, no script. Every
// string from the product goes through html_escape (report.hpp) on its way in: text() and cell()
// escape, raw() is for markup this module writes itself.
#pragma once

#include <string>
#include <vector>

namespace aosat::report {

class HtmlPage {
 public:
  explicit HtmlPage(const std::string& title);
  void raw(const std::string& markup) { body_ += markup; }
  void heading(int level, const std::string& text, const std::string& id = "");
  void paragraph(const std::string& text, const std::string& css_class = "");
  // A note that a section has nothing to show, and why (class "note").
  void note(const std::string& text);
  // A table: header cells and rows of cells, all escaped; row_class names each row's class
  // (e.g. "stream"), column_classes each column's (e.g. "samples"), both optional.
  void table(const std::vector<std::string>& header,
             const std::vector<std::vector<std::string>>& rows, const std::string& row_class = "",
             const std::vector<std::string>& column_classes = {});
  // <figure><img src=FILE width height alt><figcaption>caption</figcaption></figure>
  void image(const std::string& file, int width_px, int height_px, const std::string& caption);
  std::string finish() const;

 private:
  std::string title_, body_;
};

}  // namespace aosat::report
