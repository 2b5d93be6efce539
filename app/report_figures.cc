#include "app/report_figures.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "sim/eval/plot.h"

namespace morphd::app::figures {
namespace {

using eval::SvgEscape;
using eval::NiceTickStep;

std::string Num(double v) {
  std::ostringstream o;
  o.precision(4);
  o << (std::abs(v) < 1e-12 ? 0.0 : v);
  return o.str();
}

void Header(std::ostringstream& o, double w, double h, const std::string& title) {
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << w << "' height='" << h
    << "' viewBox='0 0 " << w << " " << h << "' font-family='sans-serif'>\n"
    << "<rect width='100%' height='100%' fill='white'/>\n"
    << "<text x='" << w / 2 << "' y='22' font-size='15' text-anchor='middle'>" << SvgEscape(title)
    << "</text>\n";
}

}  // namespace

std::string LinePanelsSvg(const std::string& title, const std::vector<Panel>& panels,
                          const std::string& x_label, int columns) {
  columns = std::max(1, std::min<int>(columns, std::max<size_t>(1, panels.size())));
  const int rows = static_cast<int>((panels.size() + columns - 1) / columns);
  const double pw = columns == 1 ? 860 : 430, ph = 170, left = 62, right = 14, top = 40;
  const double gap_y = 58, legend_h = 34;
  const double W = columns * (pw + left + right), H = top + rows * (ph + gap_y) + legend_h;
  std::ostringstream o;
  Header(o, W, H, title);
  for (size_t p = 0; p < panels.size(); ++p) {
    const Panel& panel = panels[p];
    const int r = static_cast<int>(p) / columns, c = static_cast<int>(p) % columns;
    const double x0 = c * (pw + left + right) + left, x1 = x0 + pw;
    const double y0 = top + r * (ph + gap_y) + 16, y1 = y0 + ph;
    double xlo = 1e300, xhi = -1e300, ylo = 0, yhi = 0;
    for (const Series& s : panel.series)
      for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
        xlo = std::min(xlo, s.x[i]);
        xhi = std::max(xhi, s.x[i]);
        ylo = std::min(ylo, s.y[i]);
        yhi = std::max(yhi, s.y[i]);
      }
    if (xlo > xhi) xlo = 0, xhi = 1;
    if (xhi - xlo < 1e-9) xhi = xlo + 1;
    if (yhi - ylo < 1e-9) yhi = ylo + 1;
    const double pad = 0.06 * (yhi - ylo);
    ylo -= pad;
    yhi += pad;
    auto X = [&](double v) { return x0 + (v - xlo) / (xhi - xlo) * (x1 - x0); };
    auto Y = [&](double v) { return y1 - (v - ylo) / (yhi - ylo) * (y1 - y0); };
    o << "<text x='" << x0 << "' y='" << y0 - 5 << "' font-size='12'>" << SvgEscape(panel.title)
      << "</text>\n";
    o << "<rect x='" << x0 << "' y='" << y0 << "' width='" << pw << "' height='" << ph
      << "' fill='none' stroke='#333'/>\n";
    const double ys = NiceTickStep(yhi - ylo);
    for (double v = std::ceil(ylo / ys) * ys; v <= yhi + 1e-12; v += ys)
      o << "<line x1='" << x0 << "' y1='" << Y(v) << "' x2='" << x1 << "' y2='" << Y(v)
        << "' stroke='#e2e2e2'/><text x='" << x0 - 5 << "' y='" << Y(v) + 4
        << "' font-size='10' text-anchor='end'>" << Num(v) << "</text>\n";
    const double xs = NiceTickStep(xhi - xlo);
    for (double v = std::ceil(xlo / xs) * xs; v <= xhi + 1e-12; v += xs)
      o << "<line x1='" << X(v) << "' y1='" << y1 << "' x2='" << X(v) << "' y2='" << y1 + 4
        << "' stroke='#333'/><text x='" << X(v) << "' y='" << y1 + 15
        << "' font-size='10' text-anchor='middle'>" << Num(v) << "</text>\n";
    o << "<text x='" << x0 - 46 << "' y='" << (y0 + y1) / 2 << "' font-size='11' transform='rotate(-90 "
      << x0 - 46 << " " << (y0 + y1) / 2 << ")' text-anchor='middle'>" << SvgEscape(panel.y_label)
      << "</text>\n";
    o << "<text x='" << x1 << "' y='" << y1 + 28 << "' font-size='10' text-anchor='end'>"
      << SvgEscape(x_label) << "</text>\n";
    for (const Series& s : panel.series) {
      o << "<polyline class='series' fill='none' stroke='" << s.colour << "' stroke-width='"
        << s.width << "'" << (s.dashed ? " stroke-dasharray='6 4'" : "") << " points='";
      for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
        if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]))
          o << Num(X(s.x[i])) << "," << Num(Y(s.y[i])) << " ";
      o << "'/>\n";
    }
  }
  // Legend: the first panel's series.
  if (!panels.empty()) {
    double x = 20;
    const double y = H - 14;
    for (const Series& s : panels.front().series) {
      o << "<line x1='" << x << "' y1='" << y - 4 << "' x2='" << x + 26 << "' y2='" << y - 4
        << "' stroke='" << s.colour << "' stroke-width='2.5'"
        << (s.dashed ? " stroke-dasharray='6 4'" : "") << "/><text x='" << x + 32 << "' y='" << y
        << "' font-size='12'>" << SvgEscape(s.name) << "</text>\n";
      x += 44 + 7.0 * s.name.size();
    }
  }
  o << "</svg>\n";
  return o.str();
}

std::string ContactGroupsSvg(const std::string& title, const std::vector<ContactGroup>& groups) {
  const double W = 900, left = 150, right = 20, top = 40, row_h = 16, group_gap = 34;
  const double group_h = kNumLegs * row_h + 10;
  const double H = top + groups.size() * (group_h + group_gap) + 30;
  std::ostringstream o;
  Header(o, W, H, title);
  const double x0 = left, x1 = W - right;
  for (size_t g = 0; g < groups.size(); ++g) {
    const ContactGroup& grp = groups[g];
    const double gy = top + g * (group_h + group_gap) + 14;
    o << "<text x='" << 10 << "' y='" << gy - 4 << "' font-size='13' font-weight='bold'>"
      << SvgEscape(grp.label) << "</text>\n";
    if (grp.ticks.empty()) {
      o << "<text x='" << x0 << "' y='" << gy + 20 << "' font-size='12' fill='#b00'>no ticks "
        << "(fell before the window)</text>\n";
      continue;
    }
    const double t0 = grp.ticks.front().time;
    const double t1 = std::max(grp.ticks.back().time + 0.02, t0 + 1e-3);
    auto X = [&](double t) { return x0 + (t - t0) / (t1 - t0) * (x1 - x0); };
    for (int leg = 0; leg < kNumLegs; ++leg) {
      const double y = gy + leg * row_h;
      o << "<text x='" << x0 - 8 << "' y='" << y + row_h * 0.7
        << "' font-size='11' text-anchor='end'>" << kLegNames[leg] << "</text>\n";
      for (int kind = 0; kind < 2; ++kind) {
        auto on = [&](size_t k) {
          const auto& t = grp.ticks[k];
          return kind == 0 ? t.contact[leg] : eval::ScheduledStance(t.theta, t.clock, 0.0, leg, 0.5);
        };
        size_t i = 0;
        while (i < grp.ticks.size()) {
          if (!on(i)) {
            ++i;
            continue;
          }
          size_t j = i;
          while (j < grp.ticks.size() && on(j)) ++j;
          const double xa = X(grp.ticks[i].time);
          const double xb = X(j < grp.ticks.size() ? grp.ticks[j].time : t1);
          if (kind == 0)
            o << "<rect class='contact' x='" << Num(xa) << "' y='" << y << "' width='"
              << Num(xb - xa) << "' height='" << row_h * 0.62 << "' fill='black'/>\n";
          else
            o << "<rect x='" << Num(xa) << "' y='" << y + row_h * 0.68 << "' width='"
              << Num(xb - xa) << "' height='" << row_h * 0.18 << "' fill='#999'/>\n";
          i = j;
        }
      }
    }
    const double yb = gy + kNumLegs * row_h + 2;
    const double step = NiceTickStep(t1 - t0);
    for (double t = std::ceil(t0 / step) * step; t <= t1 + 1e-9; t += step)
      o << "<text x='" << X(t) << "' y='" << yb + 10 << "' font-size='9' text-anchor='middle'>"
        << Num(t) << "</text>\n";
  }
  o << "<text x='" << W - right << "' y='" << H - 8
    << "' font-size='11' text-anchor='end'>time (s); black: foot contact, grey: the gait's "
       "reference stance (phase aligned per 2 s window for the match)</text>\n</svg>\n";
  return o.str();
}

std::string BarPanelsSvg(const std::string& title, const std::vector<BarPanel>& panels) {
  const double pw = 280, ph = 200, left = 56, right = 16, top = 40;
  const double W = std::max<size_t>(1, panels.size()) * (pw + left + right), H = top + ph + 90;
  std::ostringstream o;
  Header(o, W, H, title);
  for (size_t p = 0; p < panels.size(); ++p) {
    const BarPanel& panel = panels[p];
    const double x0 = p * (pw + left + right) + left, x1 = x0 + pw;
    const double y0 = top + 18, y1 = y0 + ph;
    double hi = 0, lo = 0;
    for (const Bar& b : panel.bars)
      if (std::isfinite(b.value)) hi = std::max(hi, b.value), lo = std::min(lo, b.value);
    if (hi - lo < 1e-12) hi = lo + 1;
    hi += 0.12 * (hi - lo);
    auto Y = [&](double v) { return y1 - (v - lo) / (hi - lo) * (y1 - y0); };
    o << "<text x='" << x0 << "' y='" << y0 - 6 << "' font-size='12'>" << SvgEscape(panel.title)
      << "</text>\n<rect x='" << x0 << "' y='" << y0 << "' width='" << pw << "' height='" << ph
      << "' fill='none' stroke='#333'/>\n";
    const double s = NiceTickStep(hi - lo);
    for (double v = std::ceil(lo / s) * s; v <= hi + 1e-12; v += s)
      o << "<line x1='" << x0 << "' y1='" << Y(v) << "' x2='" << x1 << "' y2='" << Y(v)
        << "' stroke='#e2e2e2'/><text x='" << x0 - 5 << "' y='" << Y(v) + 4
        << "' font-size='10' text-anchor='end'>" << Num(v) << "</text>\n";
    o << "<text x='" << x0 - 42 << "' y='" << (y0 + y1) / 2 << "' font-size='11' transform='rotate(-90 "
      << x0 - 42 << " " << (y0 + y1) / 2 << ")' text-anchor='middle'>" << SvgEscape(panel.y_label)
      << "</text>\n";
    const size_t n = std::max<size_t>(1, panel.bars.size());
    const double slot = pw / n, bw = slot * 0.62;
    for (size_t i = 0; i < panel.bars.size(); ++i) {
      const Bar& b = panel.bars[i];
      const double cx = x0 + (i + 0.5) * slot;
      const double v = std::isfinite(b.value) ? b.value : 0;
      const double ya = Y(std::max(v, 0.0)), yb = Y(std::min(v, 0.0));
      o << "<rect class='bar' x='" << cx - bw / 2 << "' y='" << ya << "' width='" << bw
        << "' height='" << std::max(0.5, yb - ya) << "' fill='" << b.colour << "'/>\n";
      o << "<text x='" << cx << "' y='" << ya - 4 << "' font-size='10' text-anchor='middle'>"
        << SvgEscape(b.text.empty() ? Num(b.value) : b.text) << "</text>\n";
      o << "<text x='" << cx << "' y='" << y1 + 14 << "' font-size='10' text-anchor='middle'>"
        << SvgEscape(b.label) << "</text>\n";
    }
  }
  o << "</svg>\n";
  return o.str();
}

double NonBackgroundFraction(const sim::Image& image) {
  if (image.width <= 0 || image.height <= 0) return 0;
  const uint32_t bg = image.Get(0, 0);
  size_t diff = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) diff += image.Get(x, y) != bg;
  return static_cast<double>(diff) / (static_cast<double>(image.width) * image.height);
}

}  // namespace morphd::app::figures
