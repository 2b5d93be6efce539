#include "models/model_file.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>

#include "models/layout.h"
#include "models/schedule.h"
#include "proto/observation.h"

namespace morphd::models {
namespace {

constexpr char kModelMagic[8] = {'M', 'O', 'R', 'P', 'H', 'D', 'M', '\0'};
constexpr size_t kHeader = 28;

void PutU32(std::string& s, uint32_t v) {
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutU64(std::string& s, uint64_t v) {
  for (int i = 0; i < 8; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
uint64_t GetLe(std::string_view b, size_t at, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= uint64_t{static_cast<unsigned char>(b[at + i])} << (8 * i);
  return v;
}

std::string ShapeString(const proto::Tensor& t) {
  std::string s = "[";
  for (int i = 0; i < t.shape_size(); ++i) {
    if (i) s += ',';
    s += std::to_string(t.shape(i));
  }
  return s + "]";
}

}  // namespace

uint64_t Fnv1a64(const void* data, size_t n, uint64_t h) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ull;
  }
  return h;
}

std::string Hex64(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

std::string EncodeEnvelope(std::string_view magic8, const std::string& payload) {
  std::string out(magic8.substr(0, 8));
  out.resize(8, '\0');
  PutU32(out, kModelFormatVersion);
  PutU64(out, payload.size());
  PutU64(out, Fnv1a64(payload.data(), payload.size()));
  out += payload;
  return out;
}

std::string DecodeEnvelope(std::string_view magic8, std::string_view b, const std::string& src) {
  if (b.size() < kHeader)
    throw ModelFileError(src + ": file is " + std::to_string(b.size()) +
                         " bytes, too short for the 28-byte header (truncated or not a morphd file)");
  if (std::memcmp(b.data(), magic8.data(), 8) != 0)
    throw ModelFileError(src + ": bad magic (not a morphd " +
                         std::string(magic8 == std::string_view(kModelMagic, 8) ? "model" : "checkpoint") +
                         " file)");
  const uint32_t version = static_cast<uint32_t>(GetLe(b, 8, 4));
  if (version != kModelFormatVersion)
    throw ModelFileError(src + ": format version " + std::to_string(version) +
                         " is not supported (this build reads version " +
                         std::to_string(kModelFormatVersion) + ")");
  const uint64_t size = GetLe(b, 12, 8);
  const uint64_t have = b.size() - kHeader;
  if (have < size)
    throw ModelFileError(src + ": truncated: header says " + std::to_string(size) +
                         " payload bytes, file has " + std::to_string(have));
  if (have > size)
    throw ModelFileError(src + ": " + std::to_string(have - size) +
                         " unexpected bytes after the payload");
  const uint64_t digest = GetLe(b, 20, 8);
  const uint64_t actual = Fnv1a64(b.data() + kHeader, size);
  if (digest != actual)
    throw ModelFileError(src + ": corrupt: payload digest " + Hex64(actual) +
                         " does not match the header's " + Hex64(digest));
  return std::string(b.substr(kHeader));
}

std::string EncodeModelFile(const proto::ModelFile& file) {
  std::string payload;
  google::protobuf::io::StringOutputStream raw(&payload);
  {
    google::protobuf::io::CodedOutputStream coded(&raw);
    coded.SetSerializationDeterministic(true);
    file.SerializeToCodedStream(&coded);
  }
  return EncodeEnvelope(std::string_view(kModelMagic, 8), payload);
}

std::string ValidateModelFile(const proto::ModelFile& f) {
  if (f.format_version() != kModelFormatVersion)
    return "format_version " + std::to_string(f.format_version()) + " is not " +
           std::to_string(kModelFormatVersion);
  if (!f.has_architecture()) return "no architecture";
  if (!f.architecture().has_layout_version())
    return "architecture has no layout_version: the file is from before observation layout 2 "
           "(layout 1: 51 values per history step, no trunk angular velocity; this build reads "
           "layout " + std::to_string(obs::kLayoutVersion) +
           "); retrain it on a dataset collected by this build";
  if (std::string e = ValidateArchitecture(f.architecture()); !e.empty()) return e;
  try {
    Schedule s(f.schedule());
  } catch (const std::exception& e) {
    return e.what();
  }
  const Layout L = MakeLayout(f.architecture());
  // Normalisation.
  const auto& n = f.normalization();
  auto check_norm = [](const auto& mean, const auto& std, int want, const char* what) -> std::string {
    if (mean.size() != want || std.size() != want)
      return std::string("normalization.") + what + " has " + std::to_string(mean.size()) +
             " means and " + std::to_string(std.size()) + " stds, architecture needs " +
             std::to_string(want);
    for (int i = 0; i < want; ++i)
      if (!std::isfinite(mean[i]) || !(std[i] > 0) || !std::isfinite(std[i]))
        return std::string("normalization.") + what + "[" + std::to_string(i) +
               "] is not finite or has std <= 0";
    return "";
  };
  if (auto e = check_norm(n.input_mean(), n.input_std(), L.input_dim, "input"); !e.empty()) return e;
  if (auto e = check_norm(n.action_mean(), n.action_std(), L.action_dim, "action"); !e.empty())
    return e;
  // Tensors: exactly the layout's, in order, with matching shapes.
  if (f.tensors_size() != static_cast<int>(L.tensors.size()))
    return "model has " + std::to_string(f.tensors_size()) + " tensors, architecture needs " +
           std::to_string(L.tensors.size());
  for (size_t i = 0; i < L.tensors.size(); ++i) {
    const TensorSpec& s = L.tensors[i];
    const proto::Tensor& t = f.tensors(static_cast<int>(i));
    if (t.name() != s.name)
      return "tensor " + std::to_string(i) + " is '" + t.name() + "', expected '" + s.name + "'";
    const bool shape_ok = s.cols == 0 ? (t.shape_size() == 1 && t.shape(0) == s.rows)
                                      : (t.shape_size() == 2 && t.shape(0) == s.rows &&
                                         t.shape(1) == s.cols);
    if (!shape_ok) {
      std::string want = "[";
      want += std::to_string(s.rows);
      if (s.cols) {
        want += ',';
        want += std::to_string(s.cols);
      }
      return "tensor '" + s.name + "' has shape " + ShapeString(t) + ", architecture needs " +
             want + "]";
    }
    if (static_cast<size_t>(t.data_size()) != s.size())
      return "tensor '" + s.name + "' has " + std::to_string(t.data_size()) +
             " values for shape " + ShapeString(t);
    for (float v : t.data())
      if (!std::isfinite(v)) return "tensor '" + s.name + "' holds a non-finite value";
  }
  return "";
}

proto::ModelFile DecodeModelFile(std::string_view bytes, const std::string& src) {
  const std::string payload = DecodeEnvelope(std::string_view(kModelMagic, 8), bytes, src);
  proto::ModelFile f;
  if (!f.ParseFromString(payload))
    throw ModelFileError(src + ": payload is not a valid ModelFile message");
  if (std::string e = ValidateModelFile(f); !e.empty()) throw ModelFileError(src + ": " + e);
  return f;
}

std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ModelFileError(path + ": cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteWholeFileAtomic(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw ModelFileError(path + ": cannot open for writing");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw ModelFileError(path + ": write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    throw ModelFileError(path + ": cannot rename the temporary file into place");
}

void SaveModelFile(const std::string& path, const proto::ModelFile& file) {
  if (std::string e = ValidateModelFile(file); !e.empty())
    throw ModelFileError(path + ": refusing to write an invalid model: " + e);
  WriteWholeFileAtomic(path, EncodeModelFile(file));
}

proto::ModelFile LoadModelFile(const std::string& path) {
  return DecodeModelFile(ReadWholeFile(path), path);
}

}  // namespace morphd::models
