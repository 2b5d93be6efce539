#include "app/html.h"

#include <cctype>
#include <cstring>
#include <vector>

namespace morphd::app::html {
namespace {

void EscapeInto(char ch, std::string* o) {
  switch (ch) {
    case '&': *o += "&amp;"; break;
    case '<': *o += "&lt;"; break;
    case '>': *o += "&gt;"; break;
    case '"': *o += "&quot;"; break;
    case '\'': *o += "&#39;"; break;
    default: *o += ch;
  }
}

bool StartsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

std::string Trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

// [text](href) starting at s[i] == '['; false when it is not one.
bool ParseLink(const std::string& s, size_t i, std::string* text, std::string* href, size_t* end) {
  const size_t close = s.find(']', i + 1);
  if (close == std::string::npos || close + 1 >= s.size() || s[close + 1] != '(') return false;
  const size_t paren = s.find(')', close + 2);
  if (paren == std::string::npos) return false;
  *text = s.substr(i + 1, close - i - 1);
  *href = s.substr(close + 2, paren - close - 2);
  *end = paren + 1;
  return true;
}

std::string Inline(const std::string& s) {
  std::string o;
  for (size_t i = 0; i < s.size();) {
    const char ch = s[i];
    if (ch == '\\' && i + 1 < s.size() && std::strchr("|*`[]()!\\_#", s[i + 1])) {
      EscapeInto(s[i + 1], &o);
      i += 2;
      continue;
    }
    if (ch == '`') {
      const size_t j = s.find('`', i + 1);
      if (j != std::string::npos) {
        o += "<code>" + Escape(s.substr(i + 1, j - i - 1)) + "</code>";
        i = j + 1;
        continue;
      }
    }
    if (ch == '*' && s.compare(i, 2, "**") == 0) {
      const size_t j = s.find("**", i + 2);
      if (j != std::string::npos && j > i + 2) {
        o += "<strong>" + Inline(s.substr(i + 2, j - i - 2)) + "</strong>";
        i = j + 2;
        continue;
      }
    }
    std::string text, href;
    size_t end = 0;
    if (ch == '!' && i + 1 < s.size() && s[i + 1] == '[' && ParseLink(s, i + 1, &text, &href, &end)) {
      o += "<img src=\"" + Escape(href) + "\" alt=\"" + Escape(text) + "\">";
      i = end;
      continue;
    }
    if (ch == '[' && ParseLink(s, i, &text, &href, &end)) {
      o += "<a href=\"" + Escape(href) + "\">" + Inline(text) + "</a>";
      i = end;
      continue;
    }
    EscapeInto(ch, &o);
    ++i;
  }
  return o;
}

// The cells of a table line: split at pipes that are not escaped, the outer ones dropped.
std::vector<std::string> Cells(const std::string& line) {
  std::string l = Trim(line);
  if (StartsWith(l, "|")) l.erase(0, 1);
  if (l.size() >= 1 && l.back() == '|' && !(l.size() >= 2 && l[l.size() - 2] == '\\')) l.pop_back();
  std::vector<std::string> cells;
  std::string cell;
  for (size_t i = 0; i < l.size(); ++i) {
    if (l[i] == '\\' && i + 1 < l.size() && l[i + 1] == '|') {
      cell += "\\|";
      ++i;
    } else if (l[i] == '|') {
      cells.push_back(Trim(cell));
      cell.clear();
    } else {
      cell += l[i];
    }
  }
  cells.push_back(Trim(cell));
  return cells;
}

bool IsTableRule(const std::string& line) {
  const std::string l = Trim(line);
  if (!StartsWith(l, "|")) return false;
  for (char ch : l)
    if (ch != '|' && ch != '-' && ch != ':' && ch != ' ') return false;
  return l.find('-') != std::string::npos;
}

std::string Slug(const std::string& text) {
  std::string s;
  for (char ch : text) {
    if (std::isalnum(static_cast<unsigned char>(ch))) s += static_cast<char>(std::tolower(ch));
    else if (!s.empty() && s.back() != '-') s += '-';
  }
  while (!s.empty() && s.back() == '-') s.pop_back();
  return s;
}

// An image alone on its line: ![alt](src).
bool LoneImage(const std::string& line, std::string* alt, std::string* src) {
  const std::string l = Trim(line);
  size_t end = 0;
  return StartsWith(l, "![") && ParseLink(l, 1, alt, src, &end) && end == l.size();
}

}  // namespace

std::string Escape(const std::string& text) {
  std::string o;
  o.reserve(text.size());
  for (char ch : text) EscapeInto(ch, &o);
  return o;
}

std::string FromMarkdown(const std::string& md) {
  std::vector<std::string> lines;
  for (size_t pos = 0; pos <= md.size();) {
    size_t end = md.find('\n', pos);
    if (end == std::string::npos) end = md.size();
    std::string line = md.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
    pos = end + 1;
  }
  std::string o, para;
  auto flush = [&] {
    if (!para.empty()) o += "<p>" + Inline(para) + "</p>\n";
    para.clear();
  };
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string& line = lines[i];
    const std::string t = Trim(line);
    if (StartsWith(t, "```")) {
      flush();
      std::string code;
      for (++i; i < lines.size() && !StartsWith(Trim(lines[i]), "```"); ++i) code += lines[i] + "\n";
      o += "<pre><code>" + Escape(code) + "</code></pre>\n";
      continue;
    }
    if (t.empty()) {
      flush();
      continue;
    }
    size_t level = 0;
    while (level < t.size() && t[level] == '#') ++level;
    if (level >= 1 && level <= 4 && level < t.size() && t[level] == ' ') {
      flush();
      const std::string text = Trim(t.substr(level));
      const std::string h = "h" + std::to_string(level);
      o += "<" + h + " id=\"" + Slug(text) + "\">" + Inline(text) + "</" + h + ">\n";
      continue;
    }
    if (StartsWith(t, "|") && i + 1 < lines.size() && IsTableRule(lines[i + 1])) {
      flush();
      o += "<div class=\"table\"><table>\n<thead><tr>";
      for (const auto& c : Cells(t)) o += "<th>" + Inline(c) + "</th>";
      o += "</tr></thead>\n<tbody>\n";
      for (i += 2; i < lines.size() && StartsWith(Trim(lines[i]), "|"); ++i) {
        o += "<tr>";
        for (const auto& c : Cells(lines[i])) {
          const char* cls = StartsWith(c, "FAIL") ? " class=\"fail\"" : c == "pass" ? " class=\"pass\"" : "";
          o += std::string("<td") + cls + ">" + Inline(c) + "</td>";
        }
        o += "</tr>\n";
      }
      --i;
      o += "</tbody></table></div>\n";
      continue;
    }
    if (StartsWith(t, ">")) {
      flush();
      std::string inner;
      for (; i < lines.size() && StartsWith(Trim(lines[i]), ">"); ++i) {
        const std::string q = Trim(lines[i]).substr(1);
        inner += (StartsWith(q, " ") ? q.substr(1) : q) + "\n";
      }
      --i;
      o += "<blockquote>\n" + FromMarkdown(inner) + "</blockquote>\n";
      continue;
    }
    if (StartsWith(t, "- ")) {
      flush();
      o += "<ul>\n";
      for (; i < lines.size() && StartsWith(Trim(lines[i]), "- "); ++i) {
        std::string item = Trim(lines[i]).substr(2);
        // Continuation lines (indented, not a new item) belong to the item.
        while (i + 1 < lines.size() && StartsWith(lines[i + 1], "  ") && !Trim(lines[i + 1]).empty() &&
               !StartsWith(Trim(lines[i + 1]), "- ")) {
          item += ' ';
          item += Trim(lines[++i]);
        }
        o += "<li>" + Inline(item) + "</li>\n";
      }
      --i;
      o += "</ul>\n";
      continue;
    }
    std::string alt, src;
    if (LoneImage(t, &alt, &src)) {
      flush();
      o += "<figure><a href=\"" + Escape(src) + "\"><img src=\"" + Escape(src) + "\" alt=\"" +
           Escape(alt) + "\"></a><figcaption>" + Escape(alt) + " (<code>" + Escape(src) +
           "</code>)</figcaption></figure>\n";
      continue;
    }
    para += (para.empty() ? "" : " ") + t;
  }
  flush();
  return o;
}

std::string Page(const std::string& title, const std::string& body) {
  return "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
         "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>" +
         Escape(title) +
         "</title>\n<style>\n"
         "body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;max-width:1180px;"
         "margin:0 auto;padding:16px 24px;color:#1b1b1b;background:#fff;line-height:1.45}\n"
         "h1{font-size:1.7em;margin:.4em 0}h2{margin-top:1.6em;border-bottom:1px solid #ddd}\n"
         "a{color:#0b57a4}code{background:#f2f2f2;padding:0 3px;border-radius:3px;font-size:.92em}\n"
         "pre{background:#f6f6f6;padding:8px 10px;overflow-x:auto;font-size:.85em}pre code{background:none}\n"
         "div.table{overflow-x:auto}table{border-collapse:collapse;margin:8px 0;font-size:.88em}\n"
         "th,td{border:1px solid #ccc;padding:3px 7px;text-align:left;vertical-align:top}\n"
         "th{background:#f0f0f0}td.fail{color:#a11;font-weight:600}td.pass{color:#175e20}\n"
         "figure{margin:12px 0}figure img{max-width:100%;height:auto;border:1px solid #e2e2e2}\n"
         "figcaption{font-size:.85em;color:#555}\n"
         "blockquote{margin:8px 0;padding:4px 12px;border-left:4px solid #d8a300;background:#fff8e1}\n"
         "</style>\n</head>\n<body>\n" +
         body + "</body>\n</html>\n";
}

}  // namespace morphd::app::html
