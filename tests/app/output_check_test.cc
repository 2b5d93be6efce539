// Checks what `morphd report --quick` and `morphd demo` wrote (ctest runs them first as
// fixtures: tests/app/CMakeLists.txt): every section of the report is there with its figures,
// every figure the report links exists and has drawn content, every table's JSON was written;
// the demo's picture shows robots (trunk-blue pixels, red feet in contact) and its plots exist.
// The folders come from MORPHD_REPORT_OUT / MORPHD_DEMO_OUT; without them the tests skip.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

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

}  // namespace
}  // namespace morphd::app
