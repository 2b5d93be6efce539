#include "sim/world/png.h"

#include <png.h>

#include <fstream>
#include <stdexcept>

namespace morphd::sim {

Image::Image(int w, int h, uint32_t fill) : width(w), height(h), rgb(static_cast<size_t>(w) * h * 3) {
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) Set(x, y, fill);
}

void Image::Set(int x, int y, uint32_t c) {
  if (x < 0 || y < 0 || x >= width || y >= height) return;
  uint8_t* p = &rgb[(static_cast<size_t>(y) * width + x) * 3];
  p[0] = static_cast<uint8_t>(c >> 16);
  p[1] = static_cast<uint8_t>(c >> 8);
  p[2] = static_cast<uint8_t>(c);
}

uint32_t Image::Get(int x, int y) const {
  if (x < 0 || y < 0 || x >= width || y >= height) return 0;
  const uint8_t* p = &rgb[(static_cast<size_t>(y) * width + x) * 3];
  return (uint32_t{p[0]} << 16) | (uint32_t{p[1]} << 8) | p[2];
}

std::vector<uint8_t> EncodePng(const Image& img) {
  if (img.width <= 0 || img.height <= 0 ||
      img.rgb.size() != static_cast<size_t>(img.width) * img.height * 3)
    throw std::runtime_error("EncodePng: empty image or pixel buffer of the wrong size");
  // libpng's simplified API (1.6): 8-bit RGB, its default filtering and zlib compression.
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(img.width);
  image.height = static_cast<png_uint_32>(img.height);
  image.format = PNG_FORMAT_RGB;
  png_alloc_size_t size = 0;
  if (!png_image_write_get_memory_size(image, size, /*convert_to_8bit=*/0, img.rgb.data(),
                                       /*row_stride=*/0, nullptr))
    throw std::runtime_error(std::string("EncodePng: libpng: ") + image.message);
  std::vector<uint8_t> out(size);
  if (!png_image_write_to_memory(&image, out.data(), &size, 0, img.rgb.data(), 0, nullptr))
    throw std::runtime_error(std::string("EncodePng: libpng: ") + image.message);
  out.resize(size);
  return out;
}

Image DecodePng(const std::vector<uint8_t>& bytes) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&image, bytes.data(), bytes.size()))
    throw std::runtime_error(std::string("DecodePng: libpng: ") + image.message);
  image.format = PNG_FORMAT_RGB;
  Image out;
  out.width = static_cast<int>(image.width);
  out.height = static_cast<int>(image.height);
  out.rgb.resize(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, out.rgb.data(), 0, nullptr)) {
    png_image_free(&image);
    throw std::runtime_error(std::string("DecodePng: libpng: ") + image.message);
  }
  return out;
}

void WritePng(const Image& image, const std::string& path) {
  if (image.width <= 0 || image.height <= 0) throw std::runtime_error("WritePng: empty image");
  const std::vector<uint8_t> bytes = EncodePng(image);
  std::ofstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot open '" + path + "' for writing");
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw std::runtime_error("cannot write '" + path + "'");
}

}  // namespace morphd::sim
