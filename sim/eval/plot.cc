#include "sim/eval/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace morphd::eval {
namespace {

constexpr double kW = 900, kLeft = 70, kRight = 20;

const char* GaitColour(Gait g) {
  switch (g) {
    case Gait::kBound: return "#e4d4f4";
    case Gait::kPronk: return "#d4f0d4";
    case Gait::kTrot: return "#f6d4d4";
    case Gait::kPace: return "#d4e4f8";
  }
  return "#ffffff";
}

// Time axis ticks along the bottom of a panel.
void TimeAxis(std::ostringstream& o, double t0, double t1, double y, double x0, double x1) {
  const double step = NiceTickStep(t1 - t0);
  for (double t = std::ceil(t0 / step) * step; t <= t1 + 1e-9; t += step) {
    const double x = x0 + (t - t0) / (t1 - t0) * (x1 - x0);
    o << "<line x1='" << x << "' y1='" << y << "' x2='" << x << "' y2='" << y + 4
      << "' stroke='#333'/><text x='" << x << "' y='" << y + 16
      << "' font-size='11' text-anchor='middle'>" << t << "</text>\n";
  }
}

void GaitBands(std::ostringstream& o, const std::vector<TickRecord>& ticks, double x0, double x1,
               double y0, double y1) {
  const double t0 = ticks.front().time, t1 = std::max(ticks.back().time, t0 + 1e-3);
  size_t i = 0;
  while (i < ticks.size()) {
    size_t j = i;
    while (j < ticks.size() && ticks[j].gait == ticks[i].gait) ++j;
    const double xa = x0 + (ticks[i].time - t0) / (t1 - t0) * (x1 - x0);
    const double xb = x0 + ((j < ticks.size() ? ticks[j].time : t1) - t0) / (t1 - t0) * (x1 - x0);
    o << "<rect x='" << xa << "' y='" << y0 << "' width='" << std::max(0.0, xb - xa)
      << "' height='" << y1 - y0 << "' fill='" << GaitColour(ticks[i].gait) << "'/>\n";
    o << "<text x='" << xa + 3 << "' y='" << y0 + 11 << "' font-size='10' fill='#555'>"
      << GaitName(ticks[i].gait) << "</text>\n";
    i = j;
  }
}

}  // namespace

std::string VelocitySvg(const std::vector<TickRecord>& ticks, const std::string& title) {
  std::ostringstream o;
  const double panel_h = 150, gap = 40, top = 40;
  const double H = top + 3 * (panel_h + gap);
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << kW << "' height='" << H
    << "' font-family='sans-serif'>\n<rect width='100%' height='100%' fill='white'/>\n";
  o << "<text x='" << kW / 2 << "' y='22' font-size='15' text-anchor='middle'>" << SvgEscape(title)
    << "</text>\n";
  if (ticks.empty()) {
    o << "</svg>\n";
    return o.str();
  }
  const double t0 = ticks.front().time, t1 = std::max(ticks.back().time, t0 + 1e-3);
  const char* names[3] = {"vx (m/s)", "vy (m/s)", "wz (rad/s)"};
  for (int a = 0; a < 3; ++a) {
    const double y0 = top + a * (panel_h + gap), y1 = y0 + panel_h;
    const double x0 = kLeft, x1 = kW - kRight;
    auto meas = [&](const TickRecord& t) {
      return a == 0 ? t.lin_vel_body.x() : a == 1 ? t.lin_vel_body.y() : t.ang_vel_body.z();
    };
    double lo = 1e9, hi = -1e9;
    for (const auto& t : ticks) {
      lo = std::min({lo, meas(t), static_cast<double>(t.command[a])});
      hi = std::max({hi, meas(t), static_cast<double>(t.command[a])});
    }
    lo = std::min(lo, -0.1);
    hi = std::max(hi, 0.1);
    const double pad = 0.08 * (hi - lo);
    lo -= pad;
    hi += pad;
    auto X = [&](double t) { return x0 + (t - t0) / (t1 - t0) * (x1 - x0); };
    auto Y = [&](double v) { return y1 - (v - lo) / (hi - lo) * (y1 - y0); };
    GaitBands(o, ticks, x0, x1, y0, y1);
    o << "<rect x='" << x0 << "' y='" << y0 << "' width='" << x1 - x0 << "' height='" << panel_h
      << "' fill='none' stroke='#333'/>\n";
    const double step = NiceTickStep(hi - lo);
    for (double v = std::ceil(lo / step) * step; v <= hi; v += step) {
      o << "<line x1='" << x0 << "' y1='" << Y(v) << "' x2='" << x1 << "' y2='" << Y(v)
        << "' stroke='#ddd'/><text x='" << x0 - 5 << "' y='" << Y(v) + 4
        << "' font-size='11' text-anchor='end'>" << (std::abs(v) < 1e-9 ? 0.0 : v) << "</text>\n";
    }
    o << "<text x='15' y='" << (y0 + y1) / 2 << "' font-size='12' transform='rotate(-90 15 "
      << (y0 + y1) / 2 << ")' text-anchor='middle'>" << names[a] << "</text>\n";
    for (int series = 0; series < 2; ++series) {
      o << "<polyline fill='none' stroke='" << (series == 0 ? "black" : "#1f5fd0")
        << "' stroke-width='" << (series == 0 ? 2 : 1.3) << "' points='";
      for (const auto& t : ticks)
        o << X(t.time) << "," << Y(series == 0 ? t.command[a] : meas(t)) << " ";
      o << "'/>\n";
    }
    TimeAxis(o, t0, t1, y1, x0, x1);
  }
  o << "<text x='" << kW - kRight << "' y='" << H - 8
    << "' font-size='11' text-anchor='end'>time (s); black: command, blue: measured</text>\n";
  o << "</svg>\n";
  return o.str();
}

std::string ContactSvg(const std::vector<TickRecord>& ticks, const std::string& title) {
  std::ostringstream o;
  const double row_h = 34, top = 44;
  const double H = top + kNumLegs * row_h * 1.5 + 50;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << kW << "' height='" << H
    << "' font-family='sans-serif'>\n<rect width='100%' height='100%' fill='white'/>\n";
  o << "<text x='" << kW / 2 << "' y='22' font-size='15' text-anchor='middle'>" << SvgEscape(title)
    << "</text>\n";
  if (ticks.empty()) {
    o << "</svg>\n";
    return o.str();
  }
  const double x0 = kLeft, x1 = kW - kRight;
  const double t0 = ticks.front().time, t1 = std::max(ticks.back().time + 0.02, t0 + 1e-3);
  const double y_end = top + kNumLegs * row_h * 1.5;
  GaitBands(o, ticks, x0, x1, top - 14, y_end);
  auto X = [&](double t) { return x0 + (t - t0) / (t1 - t0) * (x1 - x0); };
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const double y = top + leg * row_h * 1.5;
    o << "<text x='" << x0 - 8 << "' y='" << y + row_h * 0.55
      << "' font-size='13' text-anchor='end'>" << kLegNames[leg] << "</text>\n";
    // Measured contact (black bars) and the schedule (thin grey bars below).
    for (int kind = 0; kind < 2; ++kind) {
      size_t i = 0;
      while (i < ticks.size()) {
        auto on = [&](size_t k) {
          return kind == 0 ? ticks[k].contact[leg]
                           : ScheduledStance(ticks[k].theta, ticks[k].clock, 0.0, leg, 0.5);
        };
        if (!on(i)) {
          ++i;
          continue;
        }
        size_t j = i;
        while (j < ticks.size() && on(j)) ++j;
        const double xa = X(ticks[i].time);
        const double xb = X(j < ticks.size() ? ticks[j].time : t1);
        if (kind == 0)
          o << "<rect x='" << xa << "' y='" << y << "' width='" << xb - xa << "' height='"
            << row_h * 0.8 << "' fill='black'/>\n";
        else
          o << "<rect x='" << xa << "' y='" << y + row_h * 0.86 << "' width='" << xb - xa
            << "' height='" << row_h * 0.18 << "' fill='#888'/>\n";
        i = j;
      }
    }
  }
  TimeAxis(o, t0, t1, y_end, x0, x1);
  o << "<text x='" << kW - kRight << "' y='" << H - 8
    << "' font-size='11' text-anchor='end'>time (s); black: foot contact, grey: scheduled "
       "stance</text>\n</svg>\n";
  return o.str();
}

std::string SvgEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '\'') o += "&apos;";
    else o += c;
  }
  return o;
}

double NiceTickStep(double span) {
  if (!(span > 0)) return 1;
  const double raw = span / 4;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

std::string TickCsv(const std::vector<TickRecord>& ticks) {
  std::ostringstream o;
  o << "time_s,cmd_vx,cmd_vy,cmd_wz,gait,vx,vy,wz,roll,pitch,yaw,height_m,"
       "contact_fl,contact_fr,contact_rl,contact_rr,fallen\n";
  char line[320];
  for (const TickRecord& t : ticks) {
    std::snprintf(line, sizeof line,
                  "%.3f,%.3f,%.3f,%.3f,%s,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d,%d,%d,%d,%d\n",
                  t.time, t.command[0], t.command[1], t.command[2], std::string(GaitName(t.gait)).c_str(),
                  t.lin_vel_body.x(), t.lin_vel_body.y(), t.ang_vel_body.z(), t.rpy.x(),
                  t.rpy.y(), t.rpy.z(), t.base_height, int(t.contact[0]), int(t.contact[1]),
                  int(t.contact[2]), int(t.contact[3]), int(t.fallen));
    o << line;
  }
  return o.str();
}

}  // namespace morphd::eval
