// `morphd report`'s pieces: the command lines it prints beside every figure (parsed back by the
// verbs' own flag parser into the same message), its SVG figures, the picture helpers, and the
// verb's refusals.
#include "app/report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <google/protobuf/util/message_differencer.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "app/html.h"
#include "app/report_figures.h"
#include "proto/cli.h"
#include "proto/cli.pb.h"
#include "proto/expert.pb.h"
#include "proto/farm.pb.h"
#include "sim/world/render.h"
#include "tests/support/log_checked_test.h"

namespace morphd::app {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

class ReportTest : public testing::LogCheckedTest {};

std::vector<std::string> Words(const std::string& line) {
  std::vector<std::string> w;
  std::stringstream ss(line);
  std::string x;
  while (ss >> x) w.push_back(x);
  return w;
}

// The flags after "morphd <verb>" parse back into the message they were printed from.
template <typename M>
M ParseBack(const std::string& line, const std::string& verb) {
  auto words = Words(line);
  EXPECT_GE(words.size(), 2u);
  EXPECT_EQ(words[0], "morphd");
  EXPECT_EQ(words[1], verb);
  M m;
  const cli::VerbUsage usage{verb, "", ""};
  EXPECT_EQ(cli::ParseVerbArgs(usage, std::vector<std::string>(words.begin() + 2, words.end()), &m),
            std::nullopt)
      << line;
  return m;
}

TEST_F(ReportTest, CommandLinesParseBackIntoTheSameMessage) {
  proto::EvalConfig e;
  e.set_controller("policy");
  e.set_model("models/policies/default.model");
  e.set_robots("go1,stoch4,stoch5");
  e.set_cases("flat,slope");
  e.set_slope(15);
  e.set_seeds(3);
  e.set_duration(20);
  e.set_randomize(false);
  e.set_sampler("ddim");
  e.set_steps(10);
  const std::string line = CommandLine("eval", e);
  EXPECT_THAT(line, HasSubstr("--randomize=false"));
  EXPECT_THAT(line, HasSubstr("--slope 15"));
  EXPECT_THAT(line, Not(HasSubstr("--vx")));  // only what was set
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(ParseBack<proto::EvalConfig>(line, "eval"), e))
      << line;

  proto::FarmConfig f;
  f.set_robots("go1=1,stoch4=1");
  f.set_clock("lockstep");
  f.mutable_faults()->set_loss(0.2);
  f.mutable_faults()->set_restart_at_s(5);
  f.mutable_server()->set_model("m.model");
  f.set_summary(false);
  const std::string farm = CommandLine("farm", f);
  EXPECT_THAT(farm, HasSubstr("--faults.loss 0.2"));
  EXPECT_THAT(farm, HasSubstr("--server.model m.model"));
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(ParseBack<proto::FarmConfig>(farm, "farm"), f))
      << farm;
}

TEST_F(ReportTest, LinePanelsDrawEverySeriesAndEscapeText) {
  figures::Panel p;
  p.title = "go1 <flat> & more";
  p.y_label = "vx (m/s)";
  figures::Series a{"command", figures::kCommandColour, {0, 1, 2}, {0.5, 0.5, 0.5}, true};
  figures::Series b{"DDPM", figures::kDdpmColour, {0, 1, 2}, {0.1, 0.4, 0.45}};
  p.series = {a, b};
  const std::string svg = figures::LinePanelsSvg("title's", {p, p}, "time (s)", 2);
  EXPECT_THAT(svg, HasSubstr("<svg"));
  EXPECT_THAT(svg, HasSubstr("go1 &lt;flat&gt; &amp; more"));
  EXPECT_THAT(svg, HasSubstr("title&apos;s"));
  size_t n = 0;
  for (size_t i = svg.find("class='series'"); i != std::string::npos; i = svg.find("class='series'", i + 1)) ++n;
  EXPECT_EQ(n, 4u);  // two series in each of two panels
  EXPECT_THAT(svg, HasSubstr("stroke-dasharray"));
  // Non-finite points are left out, not printed as nan.
  p.series[1].y[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(figures::LinePanelsSvg("t", {p}, "x"), Not(HasSubstr("nan")));
}

TEST_F(ReportTest, ContactGroupsDrawContactsAndSayWhenAnEpisodeFell) {
  std::vector<eval::TickRecord> ticks(100);
  for (int i = 0; i < 100; ++i) {
    ticks[i].time = 0.02 * i;
    ticks[i].contact = {i % 20 < 10, i % 20 >= 10, i % 20 >= 10, i % 20 < 10};
    ticks[i].theta = GaitTheta(Gait::kTrot);
    ticks[i].clock = std::fmod(0.06 * i, 1.0);
  }
  const std::string svg = figures::ContactGroupsSvg("go1", {{"trot: match 0.95", ticks}, {"pronk", {}}});
  EXPECT_THAT(svg, HasSubstr("class='contact'"));
  EXPECT_THAT(svg, HasSubstr("trot: match 0.95"));
  EXPECT_THAT(svg, HasSubstr("fell before the window"));
}

TEST_F(ReportTest, BarsCarryTheirValues) {
  const std::string svg = figures::BarPanelsSvg(
      "cost", {{"time per action", "ms", {{"DDPM 60", 1.25, figures::kDdpmColour, ""}, {"DDIM 5", 0.1}}}});
  EXPECT_THAT(svg, HasSubstr("class='bar'"));
  EXPECT_THAT(svg, HasSubstr(">1.25<"));
  EXPECT_THAT(svg, HasSubstr(">DDIM 5<"));
}

TEST_F(ReportTest, StackedStripsKeepEachImageAndItsCaption) {
  sim::Image a(50, 20, 0x3E6C9E), b(80, 30, 0xD02020);
  const sim::Image s = sim::StackStrips({a, b}, {"GO1 FLAT", "stoch5 8 deg"});
  EXPECT_GE(s.width, 80);
  EXPECT_GT(s.height, 50);
  int blue = 0, red = 0, dark = 0;
  for (int y = 0; y < s.height; ++y)
    for (int x = 0; x < s.width; ++x) {
      blue += s.Get(x, y) == 0x3E6C9E;
      red += s.Get(x, y) == 0xD02020;
      dark += s.Get(x, y) == 0x101010;  // caption text
    }
  EXPECT_EQ(blue, 50 * 20);
  EXPECT_EQ(red, 80 * 30);
  EXPECT_GT(dark, 20);
  EXPECT_GT(figures::NonBackgroundFraction(s), 0.3);
  EXPECT_EQ(figures::NonBackgroundFraction(sim::Image(10, 10)), 0.0);
  EXPECT_THROW(sim::StackStrips({a}, {}), std::invalid_argument);
  EXPECT_THROW(sim::StackStrips({}, {}), std::invalid_argument);
}

int Report(const std::vector<std::string>& args) {
  for (const auto& v : ReportVerbs())
    if (v.name == "report") return v.run(args);
  return -1;
}

TEST_F(ReportTest, RefusesBadFlagsNamingThem) {
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(Report({"--sections", "tracking,dancing"}), 2);
  EXPECT_EQ(Report({"--model", "/nonexistent/x.model"}), 2);
  EXPECT_EQ(Report({"--duration", "1"}), 2);
  EXPECT_EQ(Report({"--zero_shot_model", "/nonexistent/z.model"}), 2);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(err, HasSubstr("unknown section 'dancing' (known: tracking, gaits, transitions, zero_shot, interpolation, sampling, robustness)"));
  EXPECT_THAT(err, HasSubstr("--model: no model file /nonexistent/x.model"));
  EXPECT_THAT(err, HasSubstr("--duration must be in [4, 120] s"));
  EXPECT_THAT(err, HasSubstr("--zero_shot_model: no model file /nonexistent/z.model"));
  EXPECT_EQ(ReportSections().size(), 7u);
}

// The Markdown that report.md and the demo's summary use, as HTML.
TEST_F(ReportTest, MarkdownBecomesHtmlWithTablesImagesCodeAndEscapes) {
  const std::string md =
      "# Title <x>\n\nSome **bold** and `a<b` text\nover two lines.\n\n"
      "> **QUICK run**: a note\n\n"
      "| robot | result |\n|---|---|\n| go1 | pass |\n| stoch4 | FAIL: \\|err\\| 0.2 > 0.1 |\n\n"
      "![a plot](dir/plot.svg)\n\nInline ![i](x.png) and [a link](report.md).\n\n"
      "```sh\nmorphd eval --robots a,b > out & <x>\n## not a heading\n```\n\n- one\n- two `c`\n\n### Sub\n";
  const std::string h = html::FromMarkdown(md);
  EXPECT_THAT(h, HasSubstr("<h1 id=\"title-x\">Title &lt;x&gt;</h1>"));
  EXPECT_THAT(h, HasSubstr("<p>Some <strong>bold</strong> and <code>a&lt;b</code> text over two lines.</p>"));
  EXPECT_THAT(h, HasSubstr("<blockquote>\n<p><strong>QUICK run</strong>: a note</p>\n</blockquote>"));
  EXPECT_THAT(h, HasSubstr("<thead><tr><th>robot</th><th>result</th></tr></thead>"));
  EXPECT_THAT(h, HasSubstr("<tr><td>go1</td><td class=\"pass\">pass</td></tr>"));
  EXPECT_THAT(h, HasSubstr("<td class=\"fail\">FAIL: |err| 0.2 &gt; 0.1</td>"));  // \| is a pipe in a cell
  EXPECT_THAT(h, HasSubstr("<figure><a href=\"dir/plot.svg\"><img src=\"dir/plot.svg\" alt=\"a plot\"></a>"));
  EXPECT_THAT(h, HasSubstr("Inline <img src=\"x.png\" alt=\"i\"> and <a href=\"report.md\">a link</a>."));
  EXPECT_THAT(h, HasSubstr("<pre><code>morphd eval --robots a,b &gt; out &amp; &lt;x&gt;\n## not a heading\n</code></pre>"));
  EXPECT_THAT(h, HasSubstr("<ul>\n<li>one</li>\n<li>two <code>c</code></li>\n</ul>"));
  EXPECT_THAT(h, HasSubstr("<h3 id=\"sub\">Sub</h3>"));
  EXPECT_THAT(h, Not(HasSubstr("<h2")));
  EXPECT_EQ(html::Escape("a&b<c>\"'"), "a&amp;b&lt;c&gt;&quot;&#39;");
  const std::string page = html::Page("t & u", "<p>x</p>\n");
  EXPECT_EQ(page.rfind("<!doctype html>", 0), 0u);
  EXPECT_THAT(page, HasSubstr("<title>t &amp; u</title>"));
  EXPECT_THAT(page, Not(HasSubstr("<script")));
  EXPECT_THAT(page, Not(HasSubstr("http")));
}

// report.md cut at its numbered section headings (not inside code blocks) and joined back.
TEST_F(ReportTest, ReportSplitsAtItsSectionsAndJoinsBack) {
  const std::string head = "# MorphDLoco on morphd: the paper's experiments\n\nMade by x.\n\n";
  const std::string s1 = "## 1. Velocity tracking\n\ntext\n```sh\n## 7. not a heading\n```\n\n";
  const std::string s7 = "## 7. Robustness\n\n### Pushes\n\n| a |\n|---|\n";
  const ReportParts p = SplitReport(head + s1 + s7);
  EXPECT_TRUE(p.ok);
  EXPECT_EQ(p.head, head);
  ASSERT_EQ(p.sections.size(), ReportSections().size());
  EXPECT_EQ(p.sections[0], s1);
  EXPECT_EQ(p.sections[6], s7);
  for (int i = 1; i < 6; ++i) EXPECT_EQ(p.sections[i], "") << i;
  EXPECT_EQ(JoinReport(p), head + s1 + s7);
  ReportParts q = p;
  q.sections[6] = "## 7. Robustness\n\nnew\n";
  EXPECT_EQ(JoinReport(q), head + s1 + "## 7. Robustness\n\nnew\n");
  EXPECT_FALSE(SplitReport("# Some other file\n\n## 1. x\n").ok);
}

// --sections into a folder whose report.md is not a report, or a quick report without --quick
// (or the other way round): refused naming the file, nothing run, the file left as it was.
TEST_F(ReportTest, SectionsUpdateRefusesAFileItWouldSpoil) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("morphd_report_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto write = [&](const std::string& text) { std::ofstream(dir / "report.md") << text; };
  auto read = [&] {
    std::ifstream f(dir / "report.md");
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  };
  ::testing::internal::CaptureStderr();
  write("# My notes\n");
  EXPECT_EQ(Report({"--sections", "gaits", "--out", dir.string()}), 2);
  EXPECT_EQ(read(), "# My notes\n");
  const std::string quick = "# MorphDLoco on morphd: the paper's experiments\n\n> **QUICK run** (x)\n\n## 2. All four gaits\n";
  write(quick);
  EXPECT_EQ(Report({"--sections", "gaits", "--out", dir.string()}), 2);
  EXPECT_EQ(read(), quick);
  const std::string full = "# MorphDLoco on morphd: the paper's experiments\n\nMade by y.\n\n## 2. All four gaits\n";
  write(full);
  EXPECT_EQ(Report({"--sections", "gaits", "--quick", "--out", dir.string()}), 2);
  EXPECT_EQ(read(), full);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(err, HasSubstr("is not a morphd report (no '# MorphDLoco on morphd' title)"));
  EXPECT_THAT(err, HasSubstr("is a --quick report; rerunning sections without --quick would mix"));
  EXPECT_THAT(err, HasSubstr("is a full report; rerunning sections with --quick would mix"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace morphd::app
