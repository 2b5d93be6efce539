#include "sim/world/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace morphd::sim {
namespace {

constexpr uint32_t kSky = 0xEEF3F8, kGround = 0x8C7A5B, kGroundLine = 0x4A3F2E;
constexpr uint32_t kTrunk = 0x3E6C9E, kTrunkEdge = 0x1F3550, kLegNear = 0x202020;
constexpr uint32_t kLegFar = 0x9A9A9A, kContact = 0xD02020, kFootFree = 0xFFFFFF;
constexpr uint32_t kText = 0x101010, kFallen = 0xC00000, kSeparator = 0x000000;

struct P2 {
  double x, y;  // px
};

// Fills the polygon (even-odd rule, pixel centres).
void FillPolygon(Image& img, const std::vector<P2>& poly, uint32_t color, int x0, int x1) {
  if (poly.size() < 3) return;
  double ymin = 1e18, ymax = -1e18;
  for (const auto& p : poly) {
    ymin = std::min(ymin, p.y);
    ymax = std::max(ymax, p.y);
  }
  const int ya = std::max(0, static_cast<int>(std::floor(ymin)));
  const int yb = std::min(img.height - 1, static_cast<int>(std::ceil(ymax)));
  std::vector<double> xs;
  for (int y = ya; y <= yb; ++y) {
    const double yc = y + 0.5;
    xs.clear();
    for (size_t i = 0; i < poly.size(); ++i) {
      const P2& a = poly[i];
      const P2& b = poly[(i + 1) % poly.size()];
      if ((a.y <= yc && b.y > yc) || (b.y <= yc && a.y > yc))
        xs.push_back(a.x + (yc - a.y) / (b.y - a.y) * (b.x - a.x));
    }
    std::sort(xs.begin(), xs.end());
    for (size_t i = 0; i + 1 < xs.size(); i += 2) {
      const int xa = std::max(x0, static_cast<int>(std::ceil(xs[i] - 0.5)));
      const int xb = std::min(x1 - 1, static_cast<int>(std::floor(xs[i + 1] - 0.5)));
      for (int x = xa; x <= xb; ++x) img.Set(x, y, color);
    }
  }
}

// A segment of half-width r (a capsule).
void FillCapsule(Image& img, P2 a, P2 b, double r, uint32_t color, int x0, int x1) {
  const int xa = std::max(x0, static_cast<int>(std::floor(std::min(a.x, b.x) - r)));
  const int xb = std::min(x1 - 1, static_cast<int>(std::ceil(std::max(a.x, b.x) + r)));
  const int ya = std::max(0, static_cast<int>(std::floor(std::min(a.y, b.y) - r)));
  const int yb = std::min(img.height - 1, static_cast<int>(std::ceil(std::max(a.y, b.y) + r)));
  const double dx = b.x - a.x, dy = b.y - a.y, len2 = dx * dx + dy * dy;
  for (int y = ya; y <= yb; ++y)
    for (int x = xa; x <= xb; ++x) {
      const double px = x + 0.5 - a.x, py = y + 0.5 - a.y;
      const double t = len2 > 0 ? std::clamp((px * dx + py * dy) / len2, 0.0, 1.0) : 0.0;
      const double ex = px - t * dx, ey = py - t * dy;
      if (ex * ex + ey * ey <= r * r) img.Set(x, y, color);
    }
}

void FillCircle(Image& img, P2 c, double r, uint32_t color, int x0, int x1) {
  FillCapsule(img, c, c, r, color, x0, x1);
}

std::vector<P2> ConvexHull(std::vector<P2> pts) {
  std::sort(pts.begin(), pts.end(), [](const P2& a, const P2& b) {
    return a.x < b.x || (a.x == b.x && a.y < b.y);
  });
  auto cross = [](const P2& o, const P2& a, const P2& b) {
    return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
  };
  std::vector<P2> h(2 * pts.size());
  size_t k = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(h[k - 2], h[k - 1], pts[i - 1]) <= 0) --k;
    h[k++] = pts[i - 1];
  }
  h.resize(k > 0 ? k - 1 : 0);
  return h;
}

// A 3 x 5 pixel font: digits, upper-case letters (lower case drawn as upper case, but for the
// "t" and "s" of the time labels), and a few signs; anything else is a blank.
const char* Glyph(char c) {
  switch (c) {
    case '0': return "111101101101111";
    case '1': return "010110010010111";
    case '2': return "111001111100111";
    case '3': return "111001111001111";
    case '4': return "101101111001001";
    case '5': return "111100111001111";
    case '6': return "111100111101111";
    case '7': return "111001001001001";
    case '8': return "111101111101111";
    case '9': return "111101111001111";
    case '.': return "000000000000010";
    case '-': return "000000111000000";
    case '=': return "000111000111000";
    case 't': return "010111010010011";
    case 's': return "000011110001110";
    case 'A': return "010101111101101";
    case 'B': return "110101110101110";
    case 'C': return "011100100100011";
    case 'D': return "110101101101110";
    case 'E': return "111100110100111";
    case 'F': return "111100110100100";
    case 'G': return "011100101101011";
    case 'H': return "101101111101101";
    case 'I': return "111010010010111";
    case 'J': return "001001001101010";
    case 'K': return "101101110101101";
    case 'L': return "100100100100111";
    case 'M': return "101111111101101";
    case 'N': return "101111111111101";
    case 'O': return "010101101101010";
    case 'P': return "110101110100100";
    case 'Q': return "010101101110011";
    case 'R': return "110101110101101";
    case 'S': return "011100010001110";
    case 'T': return "111010010010010";
    case 'U': return "101101101101111";
    case 'V': return "101101101101010";
    case 'W': return "101101111111101";
    case 'X': return "101101010101101";
    case 'Y': return "101101010010010";
    case 'Z': return "111001010100111";
    case ':': return "000010000010000";
    case '/': return "001001010100100";
    case '(': return "010100100100010";
    case ')': return "010001001001010";
    case '%': return "101001010100101";
    case ',': return "000000000010100";
    case '+': return "000010111010000";
    default:
      if (c >= 'a' && c <= 'z') return Glyph(static_cast<char>(c - 'a' + 'A'));
      return "000000000000000";
  }
}

void DrawText(Image& img, int x, int y, const std::string& s, int scale, uint32_t color) {
  DrawLabel(img, x, y, s, color, scale);
}

}  // namespace

void DrawLabel(Image& img, int x, int y, const std::string& s, uint32_t color, int scale) {
  for (char c : s) {
    const char* g = Glyph(c);
    for (int r = 0; r < 5; ++r)
      for (int col = 0; col < 3; ++col)
        if (g[r * 3 + col] == '1')
          for (int dy = 0; dy < scale; ++dy)
            for (int dx = 0; dx < scale; ++dx) img.Set(x + col * scale + dx, y + r * scale + dy, color);
    x += 4 * scale;
  }
}

Image StackStrips(const std::vector<Image>& strips, const std::vector<std::string>& captions) {
  if (strips.empty()) throw std::invalid_argument("StackStrips: no images");
  if (captions.size() != strips.size())
    throw std::invalid_argument("StackStrips: one caption per image");
  constexpr int kScale = 2, kCaptionH = 5 * kScale + 8, kMargin = 4;
  int width = 0, height = kMargin;
  for (const Image& s : strips) {
    if (s.width <= 0 || s.height <= 0) throw std::invalid_argument("StackStrips: an empty image");
    width = std::max(width, s.width + 2 * kMargin);
    height += kCaptionH + s.height + kMargin;
  }
  Image out(width, height, 0xFFFFFF);
  int y = kMargin;
  for (size_t i = 0; i < strips.size(); ++i) {
    DrawLabel(out, kMargin, y + 4, captions[i], kText, kScale);
    y += kCaptionH;
    for (int r = 0; r < strips[i].height; ++r)
      for (int c = 0; c < strips[i].width; ++c) out.Set(kMargin + c, y + r, strips[i].Get(c, r));
    y += strips[i].height + kMargin;
  }
  return out;
}

Snapshot TakeSnapshot(const World& world) {
  Snapshot s;
  const auto& r = world.reading();
  s.time = r.time;
  s.legs = world.Legs();
  s.trunk = world.TrunkCorners();
  s.base = r.base_pos_world;
  s.contact = r.foot_contact;
  s.fallen = r.fallen;
  return s;
}

Image RenderStrip(const std::vector<Snapshot>& frames, double slope_deg, double body_length,
                  const RenderOptions& opt) {
  if (frames.empty()) throw std::invalid_argument("RenderStrip: no frames");
  if (opt.frame_width < 32 || opt.frame_height < 32 || opt.frame_width > 4096 ||
      opt.frame_height > 4096)
    throw std::invalid_argument("RenderStrip: frame size must be in [32, 4096] px");
  const int W = opt.frame_width, H = opt.frame_height, gap = 2;
  const int n = static_cast<int>(frames.size());
  Image img(n * W + (n - 1) * gap, H, kSeparator);
  const double view = opt.view_width > 0 ? opt.view_width : 2.4 * body_length;
  const double s = W / view;  // px per m
  const double tan_s = std::tan(slope_deg * 3.14159265358979323846 / 180.0);
  const double foot_px = std::max(2.0, 0.012 * s);
  const double leg_px = std::max(1.5, 0.008 * s);

  for (int f = 0; f < n; ++f) {
    const Snapshot& sn = frames[f];
    const int x0 = f * (W + gap), x1 = x0 + W;
    const double cx = sn.base.x();
    const double cz = cx * tan_s;  // terrain under the trunk sits at 80 % of the height
    auto map = [&](const Eigen::Vector3d& p) {
      return P2{x0 + W / 2.0 + (p.x() - cx) * s, 0.8 * H - (p.z() - cz) * s};
    };
    for (int y = 0; y < H; ++y)
      for (int x = x0; x < x1; ++x) img.Set(x, y, kSky);
    // Terrain.
    const double xl = cx - view, xr = cx + view;
    const P2 gl = map({xl, 0, xl * tan_s}), gr = map({xr, 0, xr * tan_s});
    FillPolygon(img, {gl, gr, {gr.x, H + 10.0}, {gl.x, H + 10.0}}, kGround, x0, x1);
    FillCapsule(img, gl, gr, 1.0, kGroundLine, x0, x1);
    // Ticks every 10 cm along x, so that sliding shows.
    for (double tx = std::floor(xl * 10) / 10; tx <= xr; tx += 0.1) {
      const P2 a = map({tx, 0, tx * tan_s});
      FillCapsule(img, a, {a.x, a.y + 6}, 0.6, kGroundLine, x0, x1);
    }
    // Far (right) legs, trunk, near (left) legs.
    auto draw_leg = [&](int leg, uint32_t color) {
      const auto& p = sn.legs[leg].p;
      for (int k = 0; k < 3; ++k) FillCapsule(img, map(p[k]), map(p[k + 1]), leg_px, color, x0, x1);
      FillCircle(img, map(p[3]), foot_px, color, x0, x1);
      FillCircle(img, map(p[3]), foot_px - 1, sn.contact[leg] ? kContact : kFootFree, x0, x1);
    };
    draw_leg(1, kLegFar);
    draw_leg(3, kLegFar);
    std::vector<P2> pts;
    for (const auto& c : sn.trunk) pts.push_back(map(c));
    const auto hull = ConvexHull(pts);
    FillPolygon(img, hull, kTrunkEdge, x0, x1);
    // Inner fill, one pixel in (shrink toward the centroid).
    P2 cen{0, 0};
    for (const auto& p : hull) cen = {cen.x + p.x / hull.size(), cen.y + p.y / hull.size()};
    std::vector<P2> inner;
    for (const auto& p : hull) {
      const double dx = p.x - cen.x, dy = p.y - cen.y, d = std::hypot(dx, dy);
      inner.push_back(d > 2 ? P2{p.x - 2 * dx / d, p.y - 2 * dy / d} : p);
    }
    FillPolygon(img, inner, kTrunk, x0, x1);
    // A nose mark: the trunk's front (+x) end.
    const Eigen::Vector3d front = 0.25 * (sn.trunk[1] + sn.trunk[3] + sn.trunk[5] + sn.trunk[7]);
    FillCircle(img, map(front), std::max(2.0, leg_px), 0xFFD000, x0, x1);
    draw_leg(0, kLegNear);
    draw_leg(2, kLegNear);
    // Label.
    char label[32];
    std::snprintf(label, sizeof(label), "t=%.2fs", sn.time);
    DrawText(img, x0 + 4, 4, label, 2, kText);
    if (sn.fallen) DrawText(img, x0 + 4, 18, "FALLEN", 2, kFallen);
  }
  return img;
}

}  // namespace morphd::sim
