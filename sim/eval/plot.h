// SVG plots of one episode's tick log (metrics.h TickRecord), written by hand (no library):
// velocity tracking (the paper's Fig. 3 style: measured vx, vy, wz against the command) and a
// foot-contact diagram (Fig. 4 style: black bars where a foot touches, background tinted by the
// commanded gait). Pure functions; thread-safe.
#pragma once

#include <string>
#include <vector>

#include "sim/eval/metrics.h"

namespace morphd::eval {

// Three stacked panels (vx, vy, wz) of measured (blue) and commanded (black) values over time.
std::string VelocitySvg(const std::vector<TickRecord>& ticks, const std::string& title);

// One row per leg (FL, FR, RL, RR): black where in contact; below, the scheduled stance in grey;
// the background is tinted by the commanded gait (bound purple, pronk green, trot red,
// pace blue, as in the paper).
std::string ContactSvg(const std::vector<TickRecord>& ticks, const std::string& title);

// The tick log as CSV, one row per tick with a header: time, command, measured body velocity,
// roll/pitch/yaw, height, the four contacts, fallen. For looking at an episode in a spreadsheet
// or a plotting tool (what happened to the trunk through a fault, say).
std::string TickCsv(const std::vector<TickRecord>& ticks);

// Shared by the SVG writers (here and app/report_figures.cc): text escaped for SVG/XML, and
// the axis tick step of 1, 2 or 5 x 10^k that gives about four ticks over `span` (1 if span <= 0).
std::string SvgEscape(const std::string& s);
double NiceTickStep(double span);

}  // namespace morphd::eval
