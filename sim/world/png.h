// A minimal PNG writer: 8-bit RGB, no filtering, zlib stream of stored (uncompressed) deflate
// blocks, so it needs neither zlib nor libpng. Files are larger than a compressed PNG (3 bytes
// per pixel plus ~0.1 %) and open in every viewer.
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

// The PNG file's bytes for `image`.
std::vector<uint8_t> EncodePng(const Image& image);
// Writes `image` to `path`. Throws std::runtime_error naming the path on failure.
void WritePng(const Image& image, const std::string& path);

// CRC-32 (ISO 3309, as PNG uses) and Adler-32 (as zlib uses), exposed for tests.
uint32_t Crc32(const uint8_t* data, size_t n, uint32_t crc = 0);
uint32_t Adler32(const uint8_t* data, size_t n);

}  // namespace morphd::sim
