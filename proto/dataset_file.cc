#include "proto/dataset_file.h"

#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "proto/logging.h"
#include "proto/version.h"

namespace morphd::dataset {
namespace {

constexpr char kMagic[8] = {'M', 'O', 'R', 'P', 'H', 'D', 'D', 'S'};
constexpr uint32_t kChunkMagic = 0x4B4E4843;  // "CHNK" little-endian
constexpr size_t kFrameBytes = 20;
constexpr uint32_t kMaxHeaderBytes = 1u << 20;
constexpr uint32_t kMaxPayloadBytes = 1u << 30;

std::array<uint32_t, 256> MakeCrcTable() {
  std::array<uint32_t, 256> t{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}

void PutU32(char* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<char>((v >> (8 * i)) & 0xFF);
}
uint32_t GetU32(const char* p) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}

std::string Errno() { return std::strerror(errno); }

uint64_t FileSize(std::FILE* f) {
  const auto pos = ftello(f);
  fseeko(f, 0, SEEK_END);
  const auto size = ftello(f);
  fseeko(f, pos, SEEK_SET);
  return static_cast<uint64_t>(size);
}

std::string DimMismatch(const proto::DatasetHeader& h) {
  const proto::DatasetHeader c = CurrentHeader();
  auto check = [](const char* name, uint32_t got, uint32_t want) -> std::string {
    if (got == want) return "";
    return std::string(name) + " is " + std::to_string(got) + ", this build uses " +
           std::to_string(want);
  };
  for (auto e : {check("format_version", h.format_version(), c.format_version()),
                 check("layout_version", h.layout_version(), c.layout_version()),
                 check("history_dim", h.history_dim(), c.history_dim()),
                 check("profile_dim", h.profile_dim(), c.profile_dim()),
                 check("command_dim", h.command_dim(), c.command_dim()),
                 check("gait_dim", h.gait_dim(), c.gait_dim()),
                 check("action_dim", h.action_dim(), c.action_dim())})
    if (!e.empty()) return e;
  if (h.format() != c.format()) return "format is '" + h.format() + "', expected '" + c.format() + "'";
  return "";
}

// Reads and checks the file header; returns the offset of the first chunk.
uint64_t ReadHeader(std::FILE* f, const std::string& path, proto::DatasetHeader* header) {
  char head[12];
  if (std::fread(head, 1, sizeof(head), f) != sizeof(head) || std::memcmp(head, kMagic, 8) != 0)
    throw DatasetError(path + ": not a morphd dataset file (bad magic at byte 0)");
  const uint32_t len = GetU32(head + 8);
  if (len > kMaxHeaderBytes)
    throw DatasetError(path + ": corrupt header (length " + std::to_string(len) + ")");
  std::string bytes(len + 4, '\0');
  if (std::fread(bytes.data(), 1, bytes.size(), f) != bytes.size())
    throw DatasetError(path + ": file ends inside its header (truncated at creation?)");
  const uint32_t stored = GetU32(bytes.data() + len);
  const uint32_t computed = Crc32(bytes.data(), len);
  if (stored != computed)
    throw DatasetError(path + ": header checksum mismatch (file is corrupt)");
  if (!header->ParseFromArray(bytes.data(), static_cast<int>(len)))
    throw DatasetError(path + ": header does not parse (file is corrupt)");
  if (auto e = DimMismatch(*header); !e.empty())
    throw DatasetError(path + ": incompatible dataset: " + e);
  return 12 + len + 4;
}

void ToChunk(const std::vector<Sample>& samples, proto::DatasetChunk* c) {
  const int n = static_cast<int>(samples.size());
  c->set_n_samples(n);
  c->mutable_history()->Reserve(n * obs::kHistoryDim);
  c->mutable_action()->Reserve(n * obs::kActionDim);
  for (const Sample& s : samples) {
    c->mutable_history()->Add(s.input.history.begin(), s.input.history.end());
    c->mutable_profile()->Add(s.input.profile.begin(), s.input.profile.end());
    c->mutable_command()->Add(s.input.command.begin(), s.input.command.end());
    c->mutable_gait()->Add(s.input.gait.begin(), s.input.gait.end());
    c->mutable_action()->Add(s.action.begin(), s.action.end());
    c->add_robot_index(s.robot_index);
    c->add_gait_index(s.gait);
    c->add_slope_deg(s.slope_deg);
    c->add_episode_seed(s.episode_seed);
    c->add_step(s.step);
    while (c->robot_names_size() <= static_cast<int>(s.robot_index)) c->add_robot_names("");
    c->set_robot_names(static_cast<int>(s.robot_index), s.robot);
  }
}

std::string FromChunk(const proto::DatasetChunk& c, std::vector<Sample>* out) {
  const int n = static_cast<int>(c.n_samples());
  auto bad = [&](const char* col, int got, int per) {
    return got != n * per ? std::string("column ") + col + " holds " + std::to_string(got) +
                                " values for " + std::to_string(n) + " samples"
                          : std::string();
  };
  for (auto e : {bad("history", c.history_size(), obs::kHistoryDim),
                 bad("profile", c.profile_size(), obs::kProfileDim),
                 bad("command", c.command_size(), obs::kCommandDim),
                 bad("gait", c.gait_size(), obs::kGaitDim),
                 bad("action", c.action_size(), obs::kActionDim),
                 bad("robot_index", c.robot_index_size(), 1), bad("gait_index", c.gait_index_size(), 1),
                 bad("slope_deg", c.slope_deg_size(), 1), bad("episode_seed", c.episode_seed_size(), 1),
                 bad("step", c.step_size(), 1)})
    if (!e.empty()) return e;
  out->resize(n);
  for (int i = 0; i < n; ++i) {
    Sample& s = (*out)[i];
    std::memcpy(s.input.history.data(), c.history().data() + i * obs::kHistoryDim,
                sizeof(float) * obs::kHistoryDim);
    std::memcpy(s.input.profile.data(), c.profile().data() + i * obs::kProfileDim,
                sizeof(float) * obs::kProfileDim);
    std::memcpy(s.input.command.data(), c.command().data() + i * obs::kCommandDim,
                sizeof(float) * obs::kCommandDim);
    std::memcpy(s.input.gait.data(), c.gait().data() + i * obs::kGaitDim,
                sizeof(float) * obs::kGaitDim);
    std::memcpy(s.action.data(), c.action().data() + i * obs::kActionDim,
                sizeof(float) * obs::kActionDim);
    s.robot_index = c.robot_index(i);
    if (static_cast<int>(s.robot_index) >= c.robot_names_size())
      return "sample " + std::to_string(i) + " has robot_index " + std::to_string(s.robot_index) +
             " beyond the chunk's robot_names";
    s.robot = c.robot_names(static_cast<int>(s.robot_index));
    s.gait = c.gait_index(i);
    s.slope_deg = c.slope_deg(i);
    s.episode_seed = c.episode_seed(i);
    s.step = c.step(i);
  }
  return "";
}

}  // namespace

uint32_t Crc32(const void* data, size_t n, uint32_t crc) {
  static const std::array<uint32_t, 256> table = MakeCrcTable();
  const auto* p = static_cast<const unsigned char*>(data);
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) crc = table[(crc ^ p[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

proto::DatasetHeader CurrentHeader(const std::string& description) {
  proto::DatasetHeader h;
  h.set_format("morphd-dataset");
  h.set_format_version(1);
  h.set_layout_version(obs::kLayoutVersion);
  h.set_history_dim(obs::kHistoryDim);
  h.set_profile_dim(obs::kProfileDim);
  h.set_command_dim(obs::kCommandDim);
  h.set_gait_dim(obs::kGaitDim);
  h.set_action_dim(obs::kActionDim);
  h.set_created_by(std::string("morphd ") + kVersion + " (" + kSourceRevision + ")");
  h.set_description(description);
  return h;
}

// ---------------------------------------------------------------------------------- Reader

Reader::Reader(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "rb");
  if (!file_) throw DatasetError(path + ": cannot open dataset: " + Errno());
  try {
    data_start_ = ReadHeader(file_, path_, &header_);
  } catch (...) {
    std::fclose(file_);
    file_ = nullptr;
    throw;
  }
  file_size_ = FileSize(file_);
}

Reader::~Reader() {
  if (file_) std::fclose(file_);
}

void Reader::Rewind() {
  fseeko(file_, static_cast<off_t>(data_start_), SEEK_SET);
  chunk_index_ = 0;
  truncated_bytes_ = 0;
}

bool Reader::ReadChunk(proto::DatasetChunk* chunk, uint64_t* chunk_start) {
  const uint64_t start = static_cast<uint64_t>(ftello(file_));
  *chunk_start = start;
  if (start >= file_size_) return false;
  const std::string where = path_ + ": chunk " + std::to_string(chunk_index_) + " at byte " +
                            std::to_string(start);
  char frame[kFrameBytes];
  const size_t got = std::fread(frame, 1, kFrameBytes, file_);
  if (got < kFrameBytes) {
    truncated_bytes_ = got;
    return false;
  }
  if (GetU32(frame) != kChunkMagic) throw DatasetError(where + ": bad chunk magic (file is corrupt)");
  if (GetU32(frame + 16) != Crc32(frame, 16))
    throw DatasetError(where + ": chunk frame checksum mismatch (file is corrupt)");
  const uint32_t n = GetU32(frame + 4), len = GetU32(frame + 8), crc = GetU32(frame + 12);
  if (len > kMaxPayloadBytes) throw DatasetError(where + ": chunk payload too large (corrupt)");
  if (start + kFrameBytes + len > file_size_) {
    truncated_bytes_ = file_size_ - start;
    fseeko(file_, 0, SEEK_END);
    return false;
  }
  payload_.resize(len);
  if (std::fread(payload_.data(), 1, len, file_) != len)
    throw DatasetError(where + ": read error: " + Errno());
  const uint32_t computed = Crc32(payload_.data(), len);
  if (computed != crc)
    throw DatasetError(where + ": payload checksum mismatch (stored " + std::to_string(crc) +
                       ", computed " + std::to_string(computed) + "): the file is corrupt");
  if (!chunk->ParseFromString(payload_)) throw DatasetError(where + ": payload does not parse");
  if (chunk->n_samples() != n)
    throw DatasetError(where + ": frame says " + std::to_string(n) + " samples, payload " +
                       std::to_string(chunk->n_samples()));
  ++chunk_index_;
  return true;
}

bool Reader::NextChunk(std::vector<Sample>* out) {
  proto::DatasetChunk chunk;
  uint64_t start = 0;
  const uint64_t index = chunk_index_;
  if (!ReadChunk(&chunk, &start)) {
    if (truncated_bytes_ > 0)
      log::Get("dataset")->warn("{}: ignoring an incomplete last chunk ({} bytes at byte {}), "
                                "left by an interrupted write",
                                path_, truncated_bytes_, start);
    out->clear();
    return false;
  }
  if (auto e = FromChunk(chunk, out); !e.empty())
    throw DatasetError(path_ + ": chunk " + std::to_string(index) + " at byte " +
                       std::to_string(start) + ": " + e);
  return true;
}

std::vector<Sample> Reader::ReadAll() {
  Rewind();
  std::vector<Sample> all, part;
  while (NextChunk(&part)) all.insert(all.end(), part.begin(), part.end());
  return all;
}

FileSummary Reader::Validate() {
  Rewind();
  FileSummary s;
  s.header = header_;
  std::vector<Sample> part;
  uint64_t end = data_start_;
  while (NextChunk(&part)) {
    ++s.n_chunks;
    s.n_samples += part.size();
    for (const Sample& x : part) ++s.counts[{x.robot, x.gait}];
    end = static_cast<uint64_t>(ftello(file_));
  }
  s.valid_bytes = end;
  s.truncated_bytes = truncated_bytes_;
  Rewind();
  return s;
}

// ---------------------------------------------------------------------------------- Writer

Writer::Writer(const std::string& path, Mode mode, const std::string& description,
               int chunk_samples)
    : path_(path), chunk_samples_(chunk_samples) {
  if (chunk_samples < 1) throw DatasetError("dataset chunk_samples must be >= 1");
  const bool exists = std::filesystem::exists(path);
  if (mode == Mode::kCreate && exists)
    throw DatasetError(path + ": dataset already exists (append or choose another name)");
  if (mode == Mode::kAppend && !exists)
    throw DatasetError(path + ": dataset to append to does not exist");
  const bool append = exists && (mode == Mode::kAppend || mode == Mode::kCreateOrAppend);
  if (append) {
    {
      Reader r(path);  // throws on a corrupt or incompatible file
      existing_ = r.Validate();
    }
    if (existing_.truncated_bytes > 0) {
      log::Get("dataset")->warn("{}: cutting off an incomplete last chunk ({} bytes) before "
                                "appending",
                                path, existing_.truncated_bytes);
      if (::truncate(path.c_str(), static_cast<off_t>(existing_.valid_bytes)) != 0)
        throw DatasetError(path + ": cannot cut off the incomplete chunk: " + Errno());
    }
    file_ = std::fopen(path.c_str(), "ab");
    if (!file_) throw DatasetError(path + ": cannot open for append: " + Errno());
    return;
  }
  file_ = std::fopen(path.c_str(), "wb");
  if (!file_) throw DatasetError(path + ": cannot create dataset: " + Errno());
  existing_.header = CurrentHeader(description);
  std::string bytes;
  existing_.header.SerializeToString(&bytes);
  std::string out(kMagic, 8);
  char u[4];
  PutU32(u, static_cast<uint32_t>(bytes.size()));
  out.append(u, 4);
  out += bytes;
  PutU32(u, Crc32(bytes.data(), bytes.size()));
  out.append(u, 4);
  if (std::fwrite(out.data(), 1, out.size(), file_) != out.size() || std::fflush(file_) != 0)
    throw DatasetError(path + ": cannot write header: " + Errno());
  buffer_.reserve(chunk_samples_);
}

Writer::~Writer() {
  try {
    Close();
  } catch (const std::exception& e) {
    log::Get("dataset")->error("{}: closing the dataset failed: {}", path_, e.what());
  }
}

void Writer::Add(const Sample& s) {
  if (!file_) throw DatasetError(path_ + ": Add after Close");
  for (const Sample& b : buffer_)
    if (b.robot_index == s.robot_index && b.robot != s.robot)
      throw DatasetError(path_ + ": robot_index " + std::to_string(s.robot_index) +
                         " used for both '" + b.robot + "' and '" + s.robot + "'");
  buffer_.push_back(s);
  if (static_cast<int>(buffer_.size()) >= chunk_samples_) Flush();
}

void Writer::Flush() {
  if (!file_ || buffer_.empty()) return;
  proto::DatasetChunk chunk;
  ToChunk(buffer_, &chunk);
  std::string payload;
  chunk.SerializeToString(&payload);
  if (payload.size() > kMaxPayloadBytes) throw DatasetError(path_ + ": chunk too large");
  std::string out(kFrameBytes, '\0');
  PutU32(out.data(), kChunkMagic);
  PutU32(out.data() + 4, static_cast<uint32_t>(buffer_.size()));
  PutU32(out.data() + 8, static_cast<uint32_t>(payload.size()));
  PutU32(out.data() + 12, Crc32(payload.data(), payload.size()));
  PutU32(out.data() + 16, Crc32(out.data(), 16));
  out += payload;
  if (std::fwrite(out.data(), 1, out.size(), file_) != out.size() || std::fflush(file_) != 0)
    throw DatasetError(path_ + ": write failed: " + Errno());
  samples_written_ += buffer_.size();
  buffer_.clear();
}

void Writer::Close() {
  if (!file_) return;
  std::FILE* f = file_;
  try {
    Flush();
  } catch (...) {
    std::fclose(f);
    file_ = nullptr;
    throw;
  }
  file_ = nullptr;
  if (std::fclose(f) != 0) throw DatasetError(path_ + ": close failed: " + Errno());
}

}  // namespace morphd::dataset
