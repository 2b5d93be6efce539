// libFuzzer target: the dataset reader (proto/dataset_file.h Reader: magic, header checksum,
// dimensions, chunk framing and checksums, column sizes). The input is written to a file (the
// reader's interface) and read whole; bad input must come back as DatasetError.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include <spdlog/spdlog.h>

#include "proto/dataset_file.h"

static std::string Path() {
  static const std::string p = "/tmp/morphd-fuzz-dataset-" + std::to_string(::getpid()) + ".bin";
  return p;
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  spdlog::set_level(spdlog::level::off);  // a truncated tail warns; not per run
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::FILE* f = std::fopen(Path().c_str(), "wb");
  if (!f) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    morphd::dataset::Reader r(Path());
    (void)r.Validate();
    std::vector<morphd::dataset::Sample> chunk;
    while (r.NextChunk(&chunk)) {
    }
  } catch (const morphd::dataset::DatasetError&) {
  }
  return 0;
}
