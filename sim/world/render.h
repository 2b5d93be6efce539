// Pictures of an episode a person can check: a strip of side-view frames (camera on the robot's
// left, looking along -y: world x to the right, z up) drawn by a small software rasteriser and
// written as PNG (sim/world/png.h). Each frame shows the terrain line at its true slope, the
// trunk box, the legs (left legs dark, right legs light), feet in contact filled red, a 10 cm
// grid tick along the ground, and the time. Frames follow the trunk horizontally.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "sim/world/png.h"
#include "sim/world/world.h"

namespace morphd::sim {

// What one frame needs, captured from a World at one moment.
struct Snapshot {
  double time = 0;                                   // s
  std::array<LegPoints, 4> legs;                     // m, world
  std::array<Eigen::Vector3d, 8> trunk;              // m, world, box corners
  Eigen::Vector3d base = Eigen::Vector3d::Zero();    // m, world (3)
  std::array<bool, 4> contact{};
  bool fallen = false;
};

Snapshot TakeSnapshot(const World& world);

struct RenderOptions {
  int frame_width = 240;       // px
  int frame_height = 200;      // px
  double view_width = 0;       // m across one frame; 0 = 2.4 x the robot's body length
};

// One frame per snapshot, left to right, separated by 2 px. `slope_deg` draws the terrain.
Image RenderStrip(const std::vector<Snapshot>& frames, double slope_deg, double body_length,
                  const RenderOptions& options = {});

// Several strips (e.g. one per robot) stacked top to bottom on white, each under its caption
// (3 x 5 pixel font at scale 2: digits, letters, . - = : / ( ) % , +). Throws
// std::invalid_argument for no images, an empty one, or a caption count that differs.
Image StackStrips(const std::vector<Image>& strips, const std::vector<std::string>& captions);

// Draws `text` with its top left at (x, y) in that font; pixels outside the image are skipped.
void DrawLabel(Image& image, int x, int y, const std::string& text, uint32_t color, int scale = 2);

}  // namespace morphd::sim
