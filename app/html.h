// Static, self-contained HTML pages for a folder of results (the demo's and the report's
// index.html): the page is made from Markdown, its styles are inline, it has no script and
// fetches nothing from the network; images and links are relative to the folder it lies in.
#pragma once

#include <string>

namespace morphd::app::html {

// Text for HTML element content and attribute values (& < > " ' escaped).
std::string Escape(const std::string& text);

// The Markdown that report.md and the demo's summary use, as HTML: headings (#..####), paragraphs,
// tables (| a | b | with a |---| line; \| is a pipe inside a cell), fenced code blocks, "> "
// quotes, "- " lists, and inline `code`, **bold**, [text](href) and ![alt](src) (an image on a
// line of its own becomes a figure linking to the file). Anything else is kept as text, escaped.
std::string FromMarkdown(const std::string& md);

// A whole page: <!doctype html>, the title, the inline style sheet and `body` (HTML).
std::string Page(const std::string& title, const std::string& body);

}  // namespace morphd::app::html
