// PNG files of rendered frames (render.h): 8-bit RGB images written by Debian's libpng
// (simplified API, libpng 1.6), with its default filtering and zlib compression.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace morphd::sim {

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major, 3 bytes per pixel, top row first

  Image() = default;
  Image(int w, int h, uint32_t fill = 0xFFFFFF);
  void Set(int x, int y, uint32_t color);  // 0xRRGGBB; ignores pixels outside
  uint32_t Get(int x, int y) const;
};

// The PNG file's bytes for `image`. Throws std::runtime_error for an empty image or one whose
// pixel buffer does not match its size, and with libpng's message if it fails.
std::vector<uint8_t> EncodePng(const Image& image);
// The image in a PNG file's bytes (any PNG libpng reads, converted to 8-bit RGB). Throws
// std::runtime_error with libpng's message for bytes that are not a PNG.
Image DecodePng(const std::vector<uint8_t>& bytes);
// Writes `image` to `path`. Throws std::runtime_error naming the path on failure.
void WritePng(const Image& image, const std::string& path);

}  // namespace morphd::sim
