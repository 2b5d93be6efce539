// libFuzzer target: the model-file loader (models/model_file.h DecodeModelFile: header, sizes,
// checksum, payload parse, consistency). Bad input must come back as ModelFileError.
#include <cstddef>
#include <cstdint>
#include <string>

#include "models/model_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const auto f = morphd::models::DecodeModelFile(
        std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.model");
    (void)morphd::models::ValidateModelFile(f);
  } catch (const morphd::models::ModelFileError&) {
  }
  return 0;
}
