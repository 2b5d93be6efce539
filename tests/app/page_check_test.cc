// The browser check of the pages `morphd demo` and `morphd report` write (index.html, app/html.h):
// a real headless Chromium opens each page from its folder and
//  - says, for every <img>, the size it decoded to (naturalWidth x naturalHeight: 0 = the file
//    did not load), through a small script added to a copy of the page (the page has none);
//  - takes a 1280 x 2000 screenshot of the demo's page, which must show robots.png's trunk blue
//    (a colour only that picture has);
//  - and, in the same run, the same checks on a copy of the demo's folder without robots.png
//    must see that image fail to load and its pixels absent: the check can fail.
// The folders come from MORPHD_DEMO_OUT / MORPHD_REPORT_OUT (ctest sets them after its
// cli.demo_short and cli.report_quick fixtures); without one, its test skips. Without Chromium
// (MORPHD_CHROMIUM, else chromium / chromium-browser / google-chrome on PATH) the binary exits
// 77 before any test, which ctest shows as skipped (tests/app/CMakeLists.txt).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>

#include "sim/world/png.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/time_scale.h"

namespace morphd::app {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

std::string g_chromium;  // set by main()

constexpr uint32_t kTrunkBlue = 0x3E6C9E;  // sim/world/render.cc's trunk: only robots.png has it

std::string Read(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void Write(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f << text;
  ASSERT_TRUE(f) << p;
}

size_t Count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t i = s.find(what); i != std::string::npos; i = s.find(what, i + 1)) ++n;
  return n;
}

std::string Quote(const std::string& s) {
  std::string o = "'";
  for (char ch : s) o += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return o + "'";
}

std::string FindChromium() {
  if (const char* e = std::getenv("MORPHD_CHROMIUM"); e && *e) return e;
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':'))
    for (const char* name : {"chromium", "chromium-browser", "google-chrome", "google-chrome-stable"}) {
      const fs::path p = fs::path(dir) / name;
      if (access(p.c_str(), X_OK) == 0) return p.string();
    }
  return "";
}

fs::path Dir(const char* env) {
  const char* v = std::getenv(env);
  return v ? fs::absolute(v) : fs::path();
}

// A scratch folder for this test's files (kept after the run for a look at the screenshots).
fs::path Scratch(const std::string& name) {
  const char* v = std::getenv("MORPHD_PAGE_CHECK_DIR");
  const fs::path d = fs::absolute(v ? fs::path(v) : fs::temp_directory_path() / "morphd_page_check") / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Runs headless Chromium with `args` on `url`; returns its stdout. Fails the test on a non-zero
// exit (stderr is in <scratch>/chromium_stderr.txt).
std::string Chromium(const fs::path& scratch, const std::string& args, const std::string& url) {
  const std::string cmd =
      "timeout " + std::to_string(static_cast<int>(testing::TimeScaled(90))) + " " + Quote(g_chromium) +
      " --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --no-first-run "
      "--hide-scrollbars --user-data-dir=" + Quote((scratch / "profile").string()) + " " + args + " " +
      Quote(url) + " 2>>" + Quote((scratch / "chromium_stderr.txt").string());
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) {
    ADD_FAILURE() << "cannot run " << cmd;
    return "";
  }
  std::string out;
  char buf[65536];
  for (size_t n; (n = fread(buf, 1, sizeof(buf), p)) > 0;) out.append(buf, n);
  const int rc = pclose(p);
  EXPECT_EQ(rc, 0) << cmd << "\n" << Read(scratch / "chromium_stderr.txt");
  return out;
}

// Every <img> of the page in `dir` (index.html) as the browser decoded it: src -> "W x H".
// A copy of the page goes to `scratch` with a <base> naming `dir` (so the relative links
// resolve as in the original) and a script that writes the sizes into the DOM once the page
// has loaded; --dump-dom prints that DOM.
std::map<std::string, std::string> DecodedImages(const fs::path& dir, const fs::path& scratch,
                                                 size_t* count) {
  std::string page = Read(dir / "index.html");
  const size_t head = page.find("<head>");
  const size_t body = page.rfind("</body>");
  if (head == std::string::npos || body == std::string::npos) {
    ADD_FAILURE() << dir / "index.html" << " has no <head> or </body>";
    return {};
  }
  page.insert(body,
              "<script>window.addEventListener('load', () => { const p = document.createElement('pre');"
              " p.id = 'morphd-image-check'; p.textContent = Array.from(document.images).map(i =>"
              " '@' + i.getAttribute('src') + ' ' + i.naturalWidth + ' x ' + i.naturalHeight).join('\\n');"
              " document.body.appendChild(p); });</script>\n");
  page.insert(head + 6, "<base href=\"file://" + (dir.string() + "/") + "\">");
  Write(scratch / "check.html", page);
  const std::string dom = Chromium(scratch, "--virtual-time-budget=5000 --dump-dom",
                                   "file://" + (scratch / "check.html").string());
  Write(scratch / "dom.html", dom);
  const std::regex pre(R"(<pre id="morphd-image-check">([^<]*)</pre>)");
  std::smatch m;
  if (!std::regex_search(dom, m, pre)) {
    ADD_FAILURE() << "the check's script wrote nothing: the page did not load (" << scratch / "dom.html" << ")";
    return {};
  }
  std::map<std::string, std::string> sizes;
  const std::regex line(R"(@(\S+) (\d+ x \d+))");
  const std::string text = m[1];
  *count = 0;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), line); it != std::sregex_iterator(); ++it) {
    sizes[(*it)[1]] = (*it)[2];
    ++*count;
  }
  return sizes;
}

sim::Image Screenshot(const fs::path& page, const fs::path& scratch) {
  const fs::path shot = scratch / "screenshot.png";
  Chromium(scratch, "--virtual-time-budget=5000 --window-size=1280,2000 --screenshot=" + Quote(shot.string()),
           "file://" + page.string());
  const std::string png = Read(shot);
  if (png.empty()) {
    ADD_FAILURE() << "no screenshot at " << shot;
    return {};
  }
  return sim::DecodePng(std::vector<uint8_t>(png.begin(), png.end()));
}

int CountColour(const sim::Image& img, uint32_t rgb) {
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += img.Get(x, y) == rgb;
  return n;
}

class PageCheck : public testing::LogCheckedTest {};

TEST_F(PageCheck, DemoPageShowsTheRunAndEveryImageLoadsInABrowser) {
  const fs::path dir = Dir("MORPHD_DEMO_OUT");
  if (dir.empty()) GTEST_SKIP() << "MORPHD_DEMO_OUT not set (ctest sets it after cli.demo_short)";
  // What the page says is checked without a browser (output_check_test.cc DemoOutput).
  const std::string html = Read(dir / "index.html");
  ASSERT_FALSE(html.empty()) << dir / "index.html";

  const fs::path scratch = Scratch("demo");
  size_t count = 0;
  const auto sizes = DecodedImages(dir, scratch, &count);
  EXPECT_EQ(count, Count(html, "<img ")) << "one line per image of the page";
  EXPECT_GE(count, 11u);  // robots.png, latency, 6 tracking, 3 contact plots
  for (const auto& [src, size] : sizes) EXPECT_THAT(size, Not(HasSubstr("0 x 0"))) << src << " did not load";
  ASSERT_TRUE(sizes.count("robots.png"));
  EXPECT_TRUE(sizes.count("latency.svg"));
  const sim::Image shot = Screenshot(dir / "index.html", scratch);
  EXPECT_EQ(shot.width, 1280);
  EXPECT_EQ(shot.height, 2000);
  const int blue = CountColour(shot, kTrunkBlue);
  EXPECT_GT(blue, 1000) << "robots.png's trunks are not on the screenshot (" << scratch / "screenshot.png" << ")";
  // The browser decoded robots.png to the size the file has.
  const std::string png_bytes = Read(dir / "robots.png");
  ASSERT_FALSE(png_bytes.empty()) << dir / "robots.png" << " is missing";
  const sim::Image png = sim::DecodePng(std::vector<uint8_t>(png_bytes.begin(), png_bytes.end()));
  EXPECT_EQ(sizes.at("robots.png"), std::to_string(png.width) + " x " + std::to_string(png.height));

  // The same checks on the folder without robots.png: they must see it.
  const fs::path broken = Scratch("demo_without_robots_png");
  const fs::path copy = broken / "folder";
  fs::create_directories(copy);
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename() != "robots.png") fs::copy_file(e.path(), copy / e.path().filename());
  size_t broken_count = 0;
  const auto broken_sizes = DecodedImages(copy, broken, &broken_count);
  EXPECT_EQ(broken_count, count);
  ASSERT_TRUE(broken_sizes.count("robots.png"));
  EXPECT_EQ(broken_sizes.at("robots.png"), "0 x 0") << "the check did not see the missing image";
  EXPECT_EQ(CountColour(Screenshot(copy / "index.html", broken), kTrunkBlue), 0)
      << "trunk blue without robots.png: the pixel check cannot tell";
}

TEST_F(PageCheck, ReportPageHasEverySectionAndEveryFigureLoadsInABrowser) {
  const fs::path dir = Dir("MORPHD_REPORT_OUT");
  if (dir.empty()) GTEST_SKIP() << "MORPHD_REPORT_OUT not set (ctest sets it after cli.report_quick)";
  // What the page says is checked without a browser (output_check_test.cc ReportOutput).
  const std::string html = Read(dir / "index.html");
  ASSERT_FALSE(html.empty()) << dir / "index.html";
  const fs::path scratch = Scratch("report");
  size_t count = 0;
  const auto sizes = DecodedImages(dir, scratch, &count);
  EXPECT_EQ(count, Count(html, "<img "));
  EXPECT_GE(count, 7u);
  for (const auto& [src, size] : sizes) EXPECT_THAT(size, Not(HasSubstr("0 x 0"))) << src << " did not load";
}

}  // namespace
}  // namespace morphd::app

int main(int argc, char** argv) {
  ::testing::InitGoogleMock(&argc, argv);
  morphd::app::g_chromium = morphd::app::FindChromium();
  if (morphd::app::g_chromium.empty()) {
    std::printf("SKIPPED: no Chromium (MORPHD_CHROMIUM unset, no chromium / chromium-browser / "
                "google-chrome on PATH): the pages' browser check did not run. Install it with "
                "`apt-get install chromium` (./morphd.sh test does, and ./morphd.sh deps --test).\n");
    return 77;
  }
  return RUN_ALL_TESTS();
}
