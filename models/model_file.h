// Model files on disk. Format (little-endian):
//   bytes 0..7   magic "MORPHDM\0"
//   bytes 8..11  uint32 format version (kModelFormatVersion)
//   bytes 12..19 uint64 payload size in bytes
//   bytes 20..27 uint64 FNV-1a 64 digest of the payload
//   bytes 28..   payload: one serialised proto::ModelFile (proto/model.proto)
// Reading refuses, with a message that says what is wrong: a file too short for the header,
// a wrong magic, an unsupported version, a truncated or over-long payload, a digest mismatch
// (corruption), an unparsable payload, and any content that does not match its architecture
// (a missing, extra or mis-shaped tensor, normalisation of the wrong length or with std <= 0,
// a bad schedule, a non-finite weight, another observation layout).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "proto/model.pb.h"

namespace morphd::models {

inline constexpr uint32_t kModelFormatVersion = 1;

class ModelFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

uint64_t Fnv1a64(const void* data, size_t n, uint64_t h = 0xcbf29ce484222325ull);
std::string Hex64(uint64_t v);

// Header + payload bytes; deterministic for a given message.
std::string EncodeModelFile(const proto::ModelFile& file);
// Parses and validates; `source` names the file in messages. Throws ModelFileError.
proto::ModelFile DecodeModelFile(std::string_view bytes, const std::string& source);
// Writes atomically (temp file + rename). Throws ModelFileError on I/O errors.
void SaveModelFile(const std::string& path, const proto::ModelFile& file);
proto::ModelFile LoadModelFile(const std::string& path);  // throws ModelFileError
// "" when the message is complete and consistent, else what is wrong.
std::string ValidateModelFile(const proto::ModelFile& file);

// Generic envelope (same header, other magic), used for trainer checkpoints.
std::string EncodeEnvelope(std::string_view magic8, const std::string& payload);
std::string DecodeEnvelope(std::string_view magic8, std::string_view bytes, const std::string& source);
std::string ReadWholeFile(const std::string& path);                       // throws ModelFileError
void WriteWholeFileAtomic(const std::string& path, const std::string& bytes);  // throws ModelFileError

}  // namespace morphd::models
