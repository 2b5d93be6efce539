#include "sim/eval/plot.h"

#include <gtest/gtest.h>

#include "tests/support/log_checked_test.h"

namespace morphd::eval {
namespace {

using PlotTest = testing::LogCheckedTest;

std::vector<TickRecord> Ticks() {
  std::vector<TickRecord> ticks;
  for (int i = 0; i < 100; ++i) {
    TickRecord t;
    t.time = 0.02 * i;
    t.gait = i < 50 ? Gait::kBound : Gait::kPronk;
    t.theta = GaitTheta(t.gait);
    t.command = {0.5f, 0.f, 0.f};
    t.lin_vel_body.x() = 0.4;
    t.clock = 0.06 * i - static_cast<int>(0.06 * i);
    t.contact = {i % 10 < 5, false, true, i % 2 == 0};
    ticks.push_back(t);
  }
  return ticks;
}

int Count(const std::string& s, const std::string& what) {
  int n = 0;
  for (size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}

TEST_F(PlotTest, TickCsvHasAHeaderAndOneRowPerTickWithItsValues) {
  std::vector<TickRecord> ticks = Ticks();
  ticks[51].rpy.x() = -0.25;
  ticks[51].fallen = true;
  const std::string csv = TickCsv(ticks);
  EXPECT_EQ(Count(csv, "\n"), 101);  // header + 100 ticks
  EXPECT_EQ(csv.rfind("time_s,cmd_vx,cmd_vy,cmd_wz,gait,vx,vy,wz,roll,", 0), 0u);
  // tick 51: t 1.02 s, pronk, vx 0.4, roll -0.25, contacts FL (51 % 10 = 1 < 5), RL, fallen
  EXPECT_NE(csv.find("\n1.020,0.500,0.000,0.000,pronk,0.4000,0.0000,0.0000,-0.2500,0.0000,0.0000,"
                     "0.0000,1,0,1,0,1\n"),
            std::string::npos)
      << csv.substr(0, 400);
  EXPECT_EQ(TickCsv({}), csv.substr(0, csv.find('\n') + 1));  // no ticks: the header alone
}

TEST_F(PlotTest, VelocityPlotHasThreePanelsWithCommandAndMeasurement) {
  const std::string svg = VelocitySvg(Ticks(), "go1 <trot>");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_EQ(Count(svg, "<polyline"), 6);  // command + measured per panel
  EXPECT_NE(svg.find("go1 &lt;trot&gt;"), std::string::npos);  // escaped title
  EXPECT_NE(svg.find("wz (rad/s)"), std::string::npos);
}

TEST_F(PlotTest, ContactPlotDrawsOneBarPerContactRunAndGaitBands) {
  const std::string svg = ContactSvg(Ticks(), "t");
  // FL: 10 runs of contact (5 on, 5 off); FR none; RL one long run; RR 50 one-tick runs.
  EXPECT_EQ(Count(svg, "fill='black'"), 10 + 0 + 1 + 50);
  EXPECT_NE(svg.find(">bound<"), std::string::npos);
  EXPECT_NE(svg.find(">pronk<"), std::string::npos);
  EXPECT_EQ(VelocitySvg({}, "empty").find("polyline"), std::string::npos);
}

}  // namespace
}  // namespace morphd::eval
