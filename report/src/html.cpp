// The report page (html.hpp) and HTML escaping (report.hpp).
#include "html.hpp"

#include <algorithm>
#include <cstdint>

#include "aosat/report/report.hpp"

namespace aosat::report {

namespace {

// Length of the valid UTF-8 sequence at s[i] (RFC 3629: no overlongs, no surrogates, at most
// U+10FFFF), 0 when it is not one.
std::size_t utf8_length(std::string_view s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  std::size_t n = 0;
  if (c < 0x80) return 1;
  if (c >= 0xC2 && c <= 0xDF)
    n = 2;
  else if (c >= 0xE0 && c <= 0xEF)
    n = 3;
  else if (c >= 0xF0 && c <= 0xF4)
    n = 4;
  else
    return 0;
  if (i + n > s.size()) return 0;
  for (std::size_t k = 1; k < n; ++k)
    if ((b(i + k) & 0xC0) != 0x80) return 0;
  if (c == 0xE0 && b(i + 1) < 0xA0) return 0;  // overlong
  if (c == 0xED && b(i + 1) > 0x9F) return 0;  // surrogate
  if (c == 0xF0 && b(i + 1) < 0x90) return 0;  // overlong
  if (c == 0xF4 && b(i + 1) > 0x8F) return 0;  // above U+10FFFF
  return n;
}

const char* kStyle = R"(body{font-family:sans-serif;margin:1.5em auto;max-width:1260px;color:#222}
h1{font-size:1.5em}h2{font-size:1.25em;border-bottom:1px solid #ccc;margin-top:1.6em}
h3{font-size:1.05em}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.2em .5em;text-align:left;vertical-align:top}
th{background:#f0f0f0}td.num,td.samples,td.count{text-align:right;font-variant-numeric:tabular-nums}
.note{background:#fff6d8;border-left:4px solid #e0b000;padding:.4em .8em}
.bar{display:inline-block;background:#d62728;height:.8em}
figure{margin:1em 0}figcaption{font-size:.9em;color:#444}
img{max-width:100%;height:auto;border:1px solid #ddd}
nav a{margin-right:1em}
)";

}  // namespace

std::string html_escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size();) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    const std::size_t n = utf8_length(text, i);
    if (n == 0) {
      out += "\xEF\xBF\xBD";  // U+FFFD REPLACEMENT CHARACTER
      ++i;
      continue;
    }
    if (n > 1) {
      out.append(text.substr(i, n));
      i += n;
      continue;
    }
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      case '\t':
      case '\n':
        out += char(c);
        break;
      default:
        if (c < 0x20 || c == 0x7F)
          out += "\xEF\xBF\xBD";
        else
          out += char(c);
    }
    ++i;
  }
  return out;
}

HtmlPage::HtmlPage(const std::string& title) : title_(title) {}

void HtmlPage::heading(int level, const std::string& text, const std::string& id) {
  const std::string h = "h" + std::to_string(level);
  body_ += "<" + h + (id.empty() ? "" : " id=\"" + html_escape(id) + "\"") + ">" +
           html_escape(text) + "</" + h + ">\n";
}

void HtmlPage::paragraph(const std::string& text, const std::string& css_class) {
  body_ += "<p" + (css_class.empty() ? "" : " class=\"" + html_escape(css_class) + "\"") + ">" +
           html_escape(text) + "</p>\n";
}

void HtmlPage::note(const std::string& text) {
  paragraph(text, "note");
}

void HtmlPage::table(const std::vector<std::string>& header,
                     const std::vector<std::vector<std::string>>& rows,
                     const std::string& row_class, const std::vector<std::string>& column_classes) {
  body_ += "<table>\n";
  // A key-value table has no header: an all-empty header row is left out.
  if (std::any_of(header.begin(), header.end(), [](const std::string& h) { return !h.empty(); })) {
    body_ += "<tr>";
    for (const auto& h : header) body_ += "<th>" + html_escape(h) + "</th>";
    body_ += "</tr>\n";
  }
  for (const auto& r : rows) {
    body_ += row_class.empty() ? "<tr>" : "<tr class=\"" + html_escape(row_class) + "\">";
    for (std::size_t j = 0; j < r.size(); ++j) {
      const std::string& cls = j < column_classes.size() ? column_classes[j] : std::string();
      body_ += (cls.empty() ? "<td>" : "<td class=\"" + html_escape(cls) + "\">") +
               html_escape(r[j]) + "</td>";
    }
    body_ += "</tr>\n";
  }
  body_ += "</table>\n";
}

void HtmlPage::image(const std::string& file, int width_px, int height_px,
                     const std::string& caption) {
  body_ += "<figure><img src=\"" + html_escape(file) + "\" width=\"" + std::to_string(width_px) +
           "\" height=\"" + std::to_string(height_px) + "\" alt=\"" + html_escape(caption) +
           "\"><figcaption>" + html_escape(caption) + "</figcaption></figure>\n";
}

std::string HtmlPage::finish() const {
  return "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
         "<meta name=\"generator\" content=\"aosat report\">\n<title>" +
         html_escape(title_) + "</title>\n<style>\n" + kStyle + "</style>\n</head>\n<body>\n" +
         body_ + "</body>\n</html>\n";
}

}  // namespace aosat::report
