#include "proto/textproto.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <fstream>
#include <memory>
#include <optional>
#include <sstream>

namespace morphd {
namespace {

namespace pb = google::protobuf;

class Collector : public pb::io::ErrorCollector {
 public:
  explicit Collector(std::string_view source) : source_(source) {}
  void AddError(int line, int column, const std::string& message) override {
    if (!first_.empty()) return;
    std::ostringstream os;
    os << source_ << ":" << line + 1 << ":" << column + 1 << ": " << message;
    first_ = os.str();
  }
  void AddWarning(int, int, const std::string&) override {}
  const std::string& first() const { return first_; }

 private:
  std::string source_;
  std::string first_;
};

// Resolves a dotted path to (message, field); creates intermediate sub-messages.
std::pair<pb::Message*, const pb::FieldDescriptor*> Resolve(pb::Message* msg,
                                                           std::string_view path) {
  pb::Message* cur = msg;
  std::string_view rest = path;
  while (true) {
    const size_t dot = rest.find('.');
    const std::string name(rest.substr(0, dot));
    const pb::FieldDescriptor* f = cur->GetDescriptor()->FindFieldByName(name);
    if (f == nullptr) return {nullptr, nullptr};
    if (dot == std::string_view::npos) return {cur, f};
    if (f->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE || f->is_repeated())
      return {nullptr, nullptr};
    cur = cur->GetReflection()->MutableMessage(cur, f);
    rest = rest.substr(dot + 1);
  }
}

// The field a dotted path names in messages of type `d`, or nullptr; creates nothing.
const pb::FieldDescriptor* FindPath(const pb::Descriptor* d, std::string_view path) {
  std::string_view rest = path;
  while (d != nullptr) {
    const size_t dot = rest.find('.');
    const pb::FieldDescriptor* f = d->FindFieldByName(std::string(rest.substr(0, dot)));
    if (f == nullptr || dot == std::string_view::npos) return f;
    if (f->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE || f->is_repeated()) return nullptr;
    d = f->message_type();
    rest = rest.substr(dot + 1);
  }
  return nullptr;
}

void CollectFlags(const pb::Descriptor* d, const std::string& prefix, std::ostringstream& os,
                  int depth) {
  if (depth > 8) return;
  for (int i = 0; i < d->field_count(); ++i) {
    const pb::FieldDescriptor* f = d->field(i);
    const std::string path = prefix + f->name();
    if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
      if (!f->is_repeated()) CollectFlags(f->message_type(), path + ".", os, depth + 1);
      continue;
    }
    if (f->is_repeated()) continue;
    os << "  --" << path << " (" << f->type_name();
    if (f->has_default_value()) {
      std::string def;
      switch (f->cpp_type()) {
        case pb::FieldDescriptor::CPPTYPE_STRING: def = "\"" + f->default_value_string() + "\""; break;
        case pb::FieldDescriptor::CPPTYPE_BOOL: def = f->default_value_bool() ? "true" : "false"; break;
        case pb::FieldDescriptor::CPPTYPE_INT32: def = std::to_string(f->default_value_int32()); break;
        case pb::FieldDescriptor::CPPTYPE_INT64: def = std::to_string(f->default_value_int64()); break;
        case pb::FieldDescriptor::CPPTYPE_UINT32: def = std::to_string(f->default_value_uint32()); break;
        case pb::FieldDescriptor::CPPTYPE_UINT64: def = std::to_string(f->default_value_uint64()); break;
        case pb::FieldDescriptor::CPPTYPE_DOUBLE: { std::ostringstream v; v << f->default_value_double(); def = v.str(); break; }
        case pb::FieldDescriptor::CPPTYPE_FLOAT: { std::ostringstream v; v << f->default_value_float(); def = v.str(); break; }
        case pb::FieldDescriptor::CPPTYPE_ENUM: def = f->default_value_enum()->name(); break;
        default: break;
      }
      os << ", default " << def;
    }
    os << ")";
    pb::SourceLocation loc;
    if (f->GetSourceLocation(&loc)) {
      std::string c = loc.trailing_comments.empty() ? loc.leading_comments : loc.trailing_comments;
      while (!c.empty() && (c.back() == '\n' || c.back() == ' ')) c.pop_back();
      while (!c.empty() && c.front() == ' ') c.erase(c.begin());
      if (!c.empty()) os << ": " << c;
    }
    os << "\n";
  }
}

}  // namespace

void ParseTextProto(std::string_view text, std::string_view source_name, pb::Message* msg) {
  Collector collector(source_name);
  pb::TextFormat::Parser parser;
  parser.RecordErrorsTo(&collector);
  if (!parser.MergeFromString(std::string(text), msg)) {
    throw ConfigError(collector.first().empty() ? std::string(source_name) + ": parse error"
                                                : collector.first());
  }
}

void LoadTextProtoFile(const std::string& path, pb::Message* msg) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError("cannot open config file '" + path + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw ConfigError("cannot read config file '" + path + "'");
  ParseTextProto(ss.str(), path, msg);
}

std::string ToTextProto(const pb::Message& msg) {
  std::string out;
  pb::TextFormat::PrintToString(msg, &out);
  return out;
}

void SetFieldFromString(pb::Message* msg, std::string_view path, std::string_view value) {
  auto [owner, field] = Resolve(msg, path);
  if (field == nullptr)
    throw ConfigError("unknown flag --" + std::string(path) + " (no such field in " +
                      msg->GetDescriptor()->name() + ")");
  if (field->is_repeated() || field->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE)
    throw ConfigError("flag --" + std::string(path) +
                      " names a repeated or message field; set it in the config file");
  // Reuse the text-format parser for the value so that ranges and enums are checked once.
  std::string text = field->name() + ": ";
  if (field->cpp_type() == pb::FieldDescriptor::CPPTYPE_STRING) {
    text += "\"";
    for (char c : value) {
      if (c == '"' || c == '\\') text += '\\';
      text += c;
    }
    text += "\"";
  } else {
    text += std::string(value);
  }
  std::unique_ptr<pb::Message> scratch(owner->New());
  Collector collector("--" + std::string(path));
  pb::TextFormat::Parser parser;
  parser.RecordErrorsTo(&collector);
  if (!parser.ParseFromString(text, scratch.get()))
    throw ConfigError("bad value '" + std::string(value) + "' for flag --" + std::string(path) +
                      " (" + field->type_name() + " expected)");
  owner->GetReflection()->ClearField(owner, field);
  owner->MergeFrom(*scratch);
}

std::string FlagName(std::string_view flag) {
  std::string name(flag);
  for (char& c : name)
    if (c == '-') c = '_';
  return name;
}

std::vector<std::string> ApplyFlagOverrides(const std::vector<pb::Message*>& msgs,
                                            const std::vector<std::string>& args,
                                            const std::vector<std::string>& passthrough) {
  std::vector<std::string> rest;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--") {
      rest.insert(rest.end(), args.begin() + static_cast<long>(i), args.end());
      break;
    }
    if (a.rfind("--", 0) != 0 || a.size() == 2) {
      rest.push_back(a);
      continue;
    }
    std::string name = a.substr(2);
    std::optional<std::string> value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    name = FlagName(name);
    bool pass = false;
    for (const auto& p : passthrough) pass = pass || FlagName(p) == name;
    if (pass) {
      rest.push_back(a);
      continue;
    }
    pb::Message* owner = nullptr;
    const pb::FieldDescriptor* field = nullptr;
    for (pb::Message* m : msgs) {
      if (m == nullptr) continue;
      field = FindPath(m->GetDescriptor(), name);
      if (field != nullptr) {
        owner = m;
        break;
      }
    }
    if (field == nullptr) throw ConfigError("unknown flag --" + name + " (see --help)");
    if (!value) {
      if (field->cpp_type() == pb::FieldDescriptor::CPPTYPE_BOOL &&
          (i + 1 >= args.size() || (args[i + 1] != "true" && args[i + 1] != "false"))) {
        value = "true";
      } else if (i + 1 < args.size()) {
        value = args[++i];
      } else {
        throw ConfigError("flag --" + name + " needs a value");
      }
    }
    SetFieldFromString(owner, name, *value);
  }
  return rest;
}

std::vector<std::string> ApplyFlagOverrides(pb::Message* msg, const std::vector<std::string>& args,
                                            const std::vector<std::string>& passthrough) {
  return ApplyFlagOverrides(std::vector<pb::Message*>{msg}, args, passthrough);
}

std::string DescribeFlags(const pb::Message& msg) {
  std::ostringstream os;
  CollectFlags(msg.GetDescriptor(), "", os, 0);
  return os.str();
}

}  // namespace morphd
