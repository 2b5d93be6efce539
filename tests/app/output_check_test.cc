// Checks what `morphd report --quick` and `morphd demo` wrote (ctest runs them first as
// fixtures: tests/app/CMakeLists.txt): every section of the report is there with its figures,
// every figure the report links exists and has drawn content, every table's JSON was written;
// the demo's picture shows robots (trunk-blue pixels, red feet in contact) and its plots exist;
// each folder's index.html is self-contained and says what it should (page_check_test.cc opens
// them in a browser).
// The folders come from MORPHD_REPORT_OUT / MORPHD_DEMO_OUT; without them the tests skip.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "app/report.h"
#include "app/report_figures.h"
#include "sim/world/png.h"

namespace morphd::app {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string Read(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

size_t Count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t i = s.find(what); i != std::string::npos; i = s.find(what, i + 1)) ++n;
  return n;
}

// index.html (app/html.h): nothing on it comes from the network, and every relative link names
// a file in its folder.
void ExpectSelfContainedPage(const std::string& html, const fs::path& dir) {
  EXPECT_EQ(html.rfind("<!doctype html>", 0), 0u);
  EXPECT_THAT(html, HasSubstr("</html>"));
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  const std::regex ref(R"((?:src|href)="([^"]*)\")");
  int refs = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), ref); it != std::sregex_iterator(); ++it) {
    const std::string target = (*it)[1];
    EXPECT_EQ(target.find("//"), std::string::npos) << "not relative: " << target;
    if (target.empty() || target[0] == '#') continue;
    EXPECT_TRUE(fs::exists(dir / target)) << "linked but missing: " << target;
    ++refs;
  }
  EXPECT_GT(refs, 0);
}

fs::path Dir(const char* env) {
  const char* v = std::getenv(env);
  return v ? fs::path(v) : fs::path();
}

TEST(ReportOutput, EverySectionWithItsFiguresAndTables) {
  const fs::path dir = Dir("MORPHD_REPORT_OUT");
  if (dir.empty()) GTEST_SKIP() << "MORPHD_REPORT_OUT not set (ctest sets it after cli.report_quick)";
  const std::string md = Read(dir / "report.md");
  ASSERT_FALSE(md.empty()) << dir / "report.md";
  EXPECT_THAT(md, HasSubstr("QUICK run"));
  EXPECT_THAT(md, HasSubstr("s wall**"));
  for (const char* h : {"## 1. Velocity tracking", "## 2. All four gaits", "## 3. Gait transitions",
                        "## 4. Zero-shot", "## 5. Velocity interpolation", "## 6. Sampling cost",
                        "## 7. Robustness", "### The farm under faults"})
    EXPECT_THAT(md, HasSubstr(h));
  // Every linked figure exists and has drawn content.
  const std::regex image(R"(!\[[^\]]*\]\(([^)]+)\))");
  int figures = 0;
  for (auto it = std::sregex_iterator(md.begin(), md.end(), image); it != std::sregex_iterator(); ++it) {
    const std::string file = (*it)[1];
    const std::string svg = Read(dir / file);
    ASSERT_FALSE(svg.empty()) << file;
    EXPECT_EQ(svg.rfind("<svg", 0), 0u) << file;
    EXPECT_THAT(svg, HasSubstr("</svg>")) << file;
    const size_t marks = Count(svg, "<polyline") + Count(svg, "class='contact'") + Count(svg, "class='bar'") +
                         Count(svg, "fill='black'");
    EXPECT_GT(marks, 0u) << file << " draws nothing";
    EXPECT_EQ(Count(svg, "nan"), 0u) << file;
    ++figures;
  }
  // tracking x2, contacts, transitions and interpolation per robot, sampling, farm latency.
  EXPECT_GE(figures, 7);
  // Every table's JSON named by a command was written and is an object.
  const std::regex json(R"(--json ([A-Za-z0-9_]+\.json))");
  int tables = 0;
  for (auto it = std::sregex_iterator(md.begin(), md.end(), json); it != std::sregex_iterator(); ++it) {
    const std::string text = Read(dir / std::string((*it)[1]));
    EXPECT_EQ(text.rfind("{", 0), 0u) << (*it)[1];
    ++tables;
  }
  EXPECT_GE(tables, 10);
  // Zero-shot: either its table, or the plain statement that the model is missing.
  const bool missing = md.find("Not run: the zero-shot model file") != std::string::npos;
  EXPECT_EQ(missing, !fs::exists(dir / "zero_shot_stoch4_trot.svg"));
  // Robustness: expert, DDPM and BC on the same cases; the farm under faults served DDPM and BC.
  EXPECT_THAT(md, HasSubstr("| expert survived | expert vx | expert RMS err | DDPM survived | DDPM vx "
                            "| DDPM RMS err | BC survived | BC vx | BC RMS err |"));
  for (const char* run : {"baseline", "20 % loss", "delay 12 +- 6 ms", "server restart"})
    for (const char* policy : {"DDPM", "BC"})
      EXPECT_THAT(md, HasSubstr(std::string("| ") + run + " | " + policy + " | ")) << run << " " << policy;
  // index.html: the same report as a page (its browser check: page_check_test.cc).
  const std::string html = Read(dir / "index.html");
  ASSERT_FALSE(html.empty()) << dir / "index.html";
  ExpectSelfContainedPage(html, dir);
  for (const char* h : {"1. Velocity tracking", "2. All four gaits", "3. Gait transitions", "4. Zero-shot",
                        "5. Velocity interpolation", "6. Sampling cost", "7. Robustness"})
    EXPECT_THAT(html, HasSubstr(std::string("\">") + h)) << h;  // as <h2 id="...">
  EXPECT_THAT(html, HasSubstr("QUICK run"));
  EXPECT_EQ(Count(html, "<table>"), Count(md, "\n|---")) << "one HTML table per Markdown table";
  EXPECT_EQ(Count(html, "<img "), Count(md, "![")) << "every image of report.md";
  EXPECT_EQ(Count(html, "<pre><code>"), Count(md, "```sh")) << "every command block";
  // cli.report_quick_sections reran `transitions` into this folder: the head got its note, the
  // other sections are as they were (report.before.md: the file before it).
  const std::string before = Read(dir / "report.before.md");
  if (before.empty()) {
    ADD_FAILURE() << "no report.before.md: cli.report_quick_sections did not run";
  } else {
    const ReportParts a = SplitReport(before), b = SplitReport(md);
    ASSERT_TRUE(a.ok && b.ok);
    const size_t transitions = 2;
    ASSERT_EQ(ReportSections()[transitions], "transitions");
    for (size_t i = 0; i < a.sections.size(); ++i) {
      EXPECT_FALSE(b.sections[i].empty()) << ReportSections()[i];
      if (i != transitions) EXPECT_EQ(a.sections[i], b.sections[i]) << ReportSections()[i] << " changed";
    }
    EXPECT_THAT(b.head, HasSubstr("> **Updated**: section(s) transitions rerun by `morphd report"));
    EXPECT_THAT(b.head, HasSubstr("--sections transitions`"));
    // The note is the only change to the head.
    const size_t note = b.head.find("> **Updated**");
    const size_t end = b.head.find("\n\n", note);
    ASSERT_NE(end, std::string::npos);
    EXPECT_EQ(b.head.substr(0, note) + b.head.substr(end + 2), a.head);
    EXPECT_EQ(Count(md, "\n## 3. "), 1u);
  }
  // Every table row has as many cells as its header.
  std::stringstream lines(md);
  std::string line, header;
  while (std::getline(lines, line)) {
    if (line.rfind("|", 0) != 0) {
      header.clear();
      continue;
    }
    if (header.empty()) header = line;
    else if (line.rfind("|---", 0) != 0) EXPECT_EQ(Count(line, " | "), Count(header, " | ")) << line;
  }
}

TEST(DemoOutput, PictureShowsRobotsAndPlotsExist) {
  const fs::path dir = Dir("MORPHD_DEMO_OUT");
  if (dir.empty()) GTEST_SKIP() << "MORPHD_DEMO_OUT not set (ctest sets it after cli.demo_short)";
  const std::string png = Read(dir / "robots.png");
  ASSERT_FALSE(png.empty());
  const sim::Image img = sim::DecodePng(std::vector<uint8_t>(png.begin(), png.end()));
  EXPECT_GT(img.width, 200);
  EXPECT_GT(img.height, 6 * 100);  // six strips: three robots, flat and slope
  int trunk = 0, contact = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      trunk += img.Get(x, y) == 0x3E6C9E;
      contact += img.Get(x, y) == 0xD02020;
    }
  EXPECT_GT(trunk, 6 * 6 * 50) << "trunks drawn in every frame";
  EXPECT_GT(contact, 0) << "feet in contact drawn";
  EXPECT_GT(figures::NonBackgroundFraction(img), 0.3);
  EXPECT_THAT(Read(dir / "latency.svg"), HasSubstr("<polyline"));
  for (const char* r : {"go1", "stoch4", "stoch5"})
    for (const char* t : {"flat", "slope"})
      EXPECT_THAT(Read(dir / (std::string("tracking_") + r + "_" + t + ".svg")), HasSubstr("<polyline"))
          << r << " " << t;
  EXPECT_EQ(Read(dir / "farm.json").rfind("{", 0), 0u);
}

TEST(DemoOutput, PageSaysWhatRanWithTheSummaryAndTheImages) {
  const fs::path dir = Dir("MORPHD_DEMO_OUT");
  if (dir.empty()) GTEST_SKIP() << "MORPHD_DEMO_OUT not set (ctest sets it after cli.demo_short)";
  const std::string html = Read(dir / "index.html");
  ASSERT_FALSE(html.empty()) << dir / "index.html";
  ExpectSelfContainedPage(html, dir);
  EXPECT_THAT(html, HasSubstr("What is simulated"));
  EXPECT_THAT(html, HasSubstr("No real robot is involved"));
  EXPECT_THAT(html, HasSubstr("<code>morphdloco-"));  // the served model's identity
  EXPECT_THAT(html, HasSubstr("default.model</code>"));
  // The closing table: six rows, each robot flat and on the slope.
  EXPECT_THAT(html, HasSubstr("<th>robot</th><th>terrain</th><th>survived</th>"));
  for (const char* robot : {"go1", "stoch4", "stoch5"})
    EXPECT_EQ(Count(html, "<tr><td>" + std::string(robot) + "</td>"), 2u) << robot;
  EXPECT_THAT(html, HasSubstr("<th>requests</th>"));  // the capacity stage's table
  EXPECT_THAT(html, HasSubstr("<img src=\"robots.png\""));
  EXPECT_THAT(html, HasSubstr("<img src=\"latency.svg\""));
  for (const char* r : {"go1", "stoch4", "stoch5"}) {
    EXPECT_THAT(html, HasSubstr("<img src=\"tracking_" + std::string(r) + "_slope.svg\"")) << r;
    EXPECT_THAT(html, HasSubstr("<img src=\"contacts_" + std::string(r) + ".svg\"")) << r;
  }
  EXPECT_EQ(html.find(" nan"), std::string::npos);
}

}  // namespace
}  // namespace morphd::app
