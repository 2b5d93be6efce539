// The figures of `morphd report` and `morphd demo`, written by hand as SVG (no library; they
// render on a code-hosting site): line plots in panels (several controllers over time), foot
// contacts of several short episodes stacked (one per gait), grouped bars (cost against
// quality); a check that a rendered image is not blank.
// Pure functions; thread-safe.
#pragma once

#include <string>
#include <vector>

#include "sim/eval/metrics.h"
#include "sim/world/png.h"

namespace morphd::app::figures {

// Colours used for the same controller in every figure.
inline constexpr const char* kCommandColour = "#000000";
inline constexpr const char* kExpertColour = "#7a7a7a";
inline constexpr const char* kDdpmColour = "#1f5fd0";
inline constexpr const char* kBcColour = "#e07b00";
inline constexpr const char* kZeroShotColour = "#2a9d3a";

struct Series {
  std::string name;               // legend text
  std::string colour = kDdpmColour;
  std::vector<double> x, y;       // same length
  bool dashed = false;
  double width = 1.4;             // stroke width, px
};

struct Panel {
  std::string title;              // above the panel
  std::string y_label;
  std::vector<Series> series;
};

// Panels in a grid of `columns` columns, each with its own y range (covering every series and
// 0), a shared x label, and one legend (the series names of the first panel) at the bottom.
std::string LinePanelsSvg(const std::string& title, const std::vector<Panel>& panels,
                          const std::string& x_label, int columns = 1);

// One short episode window per row group (e.g. one gait): for each of the four legs a black bar
// where the foot touches and a thin grey bar where the reference schedule puts it in stance.
struct ContactGroup {
  std::string label;                    // "trot: match 0.95"
  std::vector<eval::TickRecord> ticks;  // the window to draw (its own time axis)
};
std::string ContactGroupsSvg(const std::string& title, const std::vector<ContactGroup>& groups);

// Grouped bars: each panel a set of bars with a value label over each.
struct Bar {
  std::string label;
  double value = 0;
  std::string colour = kDdpmColour;
  std::string text;                     // printed over the bar ("" = the value, 3 digits)
};
struct BarPanel {
  std::string title, y_label;
  std::vector<Bar> bars;
};
std::string BarPanelsSvg(const std::string& title, const std::vector<BarPanel>& panels);

// Fraction of pixels that differ from the image's top-left pixel (a blank image gives 0).
double NonBackgroundFraction(const sim::Image& image);

}  // namespace morphd::app::figures
