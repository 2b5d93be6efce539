#include "sim/world/render.h"

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <iterator>

#include "sim/world/png.h"
#include "tests/support/log_checked_test.h"

namespace morphd::sim {
namespace {

using RenderTest = testing::LogCheckedTest;

TEST_F(RenderTest, PngIsAPngAndReadsBackPixelForPixel) {
  Image img(300, 250, 0x123456);
  img.Set(1, 2, 0xFF0000);
  for (int x = 0; x < 300; ++x) img.Set(x, 100 + x % 7, 0x00FF00 + x);  // some structure
  EXPECT_EQ(img.Get(1, 2), 0xFF0000u);
  EXPECT_EQ(img.Get(0, 0), 0x123456u);
  const auto png = EncodePng(img);
  const uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  ASSERT_GT(png.size(), 8u + 25u);
  EXPECT_EQ(std::memcmp(png.data(), sig, 8), 0);
  EXPECT_EQ(std::memcmp(png.data() + 12, "IHDR", 4), 0);
  EXPECT_EQ(png[16 + 3], 44);   // width 300 = 0x12C
  EXPECT_EQ(png[16 + 2], 1);
  EXPECT_EQ(png[20 + 3], 250);  // height
  EXPECT_LT(png.size(), img.rgb.size() / 10);  // compressed (the old stored writer: 100.1 %)
  const Image back = DecodePng(png);
  EXPECT_EQ(back.width, 300);
  EXPECT_EQ(back.height, 250);
  EXPECT_EQ(back.rgb, img.rgb);
}

TEST_F(RenderTest, PngRefusesEmptyImagesAndNonPngBytes) {
  EXPECT_THROW(EncodePng(Image{}), std::runtime_error);
  Image bad(4, 4);
  bad.rgb.resize(5);
  EXPECT_THROW(EncodePng(bad), std::runtime_error);
  EXPECT_THROW(DecodePng({1, 2, 3, 4}), std::runtime_error);
  EXPECT_THROW(WritePng(Image(2, 2), "no-such-folder-for-the-png-test/x.png"), std::runtime_error);
}

TEST_F(RenderTest, StripShowsTerrainTrunkAndFeet) {
  EpisodeConfig ep;
  ep.robot = LoadRobot("go1");
  ep.slope_deg = 15;
  World w(ep);
  std::vector<Snapshot> frames;
  for (int k = 0; k < 3; ++k) {
    for (int i = 0; i < 10; ++i) w.Step({});
    frames.push_back(TakeSnapshot(w));
  }
  const Image img = RenderStrip(frames, ep.slope_deg, ep.robot.profile().body_length());
  EXPECT_EQ(img.width, 3 * 240 + 2 * 2);
  EXPECT_EQ(img.height, 200);
  int trunk = 0, ground = 0, contact = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < 240; ++x) {
      const uint32_t c = img.Get(x, y);
      trunk += c == 0x3E6C9E;
      ground += c == 0x8C7A5B;
      contact += c == 0xD02020;
    }
  EXPECT_GT(trunk, 200);     // the trunk box, seen from the side
  EXPECT_GT(ground, 2000);   // the terrain below
  EXPECT_GT(contact, 4);     // feet in contact drawn red
  // The terrain is inclined: on the left of a frame the ground starts lower than on the right.
  auto ground_top = [&](int x) {
    for (int y = 0; y < img.height; ++y)
      if (img.Get(x, y) == 0x8C7A5B) return y;
    return img.height;
  };
  EXPECT_GT(ground_top(10), ground_top(230) + 20);
  EXPECT_THROW(RenderStrip({}, 0, 0.4), std::invalid_argument);
}

}  // namespace
}  // namespace morphd::sim
