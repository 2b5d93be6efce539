// The expert dataset file: chunked, self-describing, checksummed and appendable. The collector
// (`morphd collect`, sim/experts/) writes it; the trainer (`morphd train --data`) reads it.
//
// On disk (all integers little-endian):
//   file   = magic "MORPHDDS" (8 bytes) | u32 header_len | header | u32 crc32(header) | chunk*
//   header = a serialized proto::DatasetHeader (proto/dataset.proto)
//   chunk  = u32 "CHNK" | u32 n_samples | u32 payload_len | u32 crc32(payload)
//            | u32 crc32(the 16 bytes before) | payload
//   payload = a serialized proto::DatasetChunk (column-wise samples)
// CRC32 is the IEEE/zlib polynomial (0xEDB88320 reflected).
//
// A chunk is written with one write and flushed, so a crash loses at most the chunk being
// written: a truncated tail (a frame or payload cut short at the end of the file) is reported
// and skipped by the Reader, and cut off by Writer::Open in append mode. Anything else that is
// wrong (bad magic, checksum mismatch, header dimensions that differ from this build's) is
// refused with a DatasetError naming the file, chunk index and byte offset.
//
// Thread-safety: a Writer or Reader is used by one thread at a time.
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "proto/dataset.pb.h"
#include "proto/observation.h"

namespace morphd::dataset {

class DatasetError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One training sample: what the policy is conditioned on, the expert's action, and tags.
struct Sample {
  obs::PolicyInput input;   // history, profile, command, gait (physical units)
  obs::Action action{};     // the expert's action, rad relative to the default posture
  std::string robot;        // "go1", "stoch4", "stoch5"
  uint32_t robot_index = 0; // the collector's index for `robot` (same name <-> same index)
  uint32_t gait = 0;        // morphd::Gait value
  float slope_deg = 0.f;    // terrain incline, degrees (0 = flat)
  uint64_t episode_seed = 0;
  uint32_t step = 0;        // control tick within the episode
};

// CRC32 (IEEE) of `n` bytes, continuing from `crc` (0 to start).
uint32_t Crc32(const void* data, size_t n, uint32_t crc = 0);

// The header this build writes (current layout version and dimensions).
proto::DatasetHeader CurrentHeader(const std::string& description = "");

// What Reader::Validate and Writer::Open found in a file.
struct FileSummary {
  proto::DatasetHeader header;
  uint64_t n_samples = 0;
  uint64_t n_chunks = 0;
  uint64_t valid_bytes = 0;      // offset just past the last complete chunk
  uint64_t truncated_bytes = 0;  // bytes of an incomplete tail chunk (0 = none)
  // Sample counts by (robot name, gait value).
  std::map<std::pair<std::string, uint32_t>, uint64_t> counts;
};

class Writer {
 public:
  enum class Mode {
    kCreate,          // the file must not exist
    kTruncate,        // create or overwrite
    kAppend,          // the file must exist and be valid; new chunks go after the last one
    kCreateOrAppend,  // append when the file exists, else create
  };
  // Opens `path`. `chunk_samples` samples are buffered before a chunk is written (>= 1).
  // In append modes an existing file is validated first (see Reader::Validate); a truncated
  // tail chunk is cut off with a warning log. Throws DatasetError.
  Writer(const std::string& path, Mode mode, const std::string& description = "",
         int chunk_samples = 2048);
  ~Writer();  // Close(); errors are logged, not thrown.
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Buffers one sample; writes a chunk when the buffer is full. Throws DatasetError on a write
  // failure or when `s.robot_index` was already used for another robot name in this chunk.
  void Add(const Sample& s);
  // Writes the buffered samples (if any) as one chunk and flushes the stream.
  void Flush();
  // Flush and close; further calls do nothing.
  void Close();

  // What the file held when it was opened (zero counts for a new file).
  const FileSummary& existing() const { return existing_; }
  uint64_t samples_written() const { return samples_written_; }  // by this Writer
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  int chunk_samples_;
  FileSummary existing_;
  std::vector<Sample> buffer_;
  uint64_t samples_written_ = 0;
};

class Reader {
 public:
  // Opens `path` and checks the magic, the header checksum and its dimensions (they must equal
  // this build's). Throws DatasetError with a message naming what was wrong.
  explicit Reader(const std::string& path);
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  const proto::DatasetHeader& header() const { return header_; }

  // Reads the next chunk into `out` (replacing its contents). Returns false at the end of the
  // file; a truncated tail chunk ends the file with a warning log. Throws DatasetError on a
  // corrupt chunk (checksum, framing, inconsistent column sizes).
  bool NextChunk(std::vector<Sample>* out);
  // Starts again from the first chunk.
  void Rewind();
  // Every sample of the file (throws like NextChunk).
  std::vector<Sample> ReadAll();
  // Scans the whole file, checking every chunk, and summarises it (rewinds afterwards).
  FileSummary Validate();

 private:
  // Reads one chunk frame and payload; returns false at a clean or truncated end.
  bool ReadChunk(proto::DatasetChunk* chunk, uint64_t* chunk_start);

  std::string path_;
  std::FILE* file_ = nullptr;
  proto::DatasetHeader header_;
  uint64_t data_start_ = 0;    // offset of the first chunk
  uint64_t file_size_ = 0;
  uint64_t chunk_index_ = 0;   // of the next chunk to read
  uint64_t truncated_bytes_ = 0;
  std::string payload_;        // reused buffer
};

}  // namespace morphd::dataset
