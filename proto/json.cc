#include "proto/json.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

#include <google/protobuf/message.h>
#include <google/protobuf/util/json_util.h>

namespace morphd::json {

std::string Print(const google::protobuf::Message& m) {
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;
  std::string out;
  const auto status = google::protobuf::util::MessageToJsonString(m, &out, options);
  if (!status.ok())
    throw std::runtime_error("JSON of " + m.GetTypeName() + ": " + status.ToString());
  return out;
}

std::string PrintWithMembers(
    const google::protobuf::Message& head,
    const std::vector<std::pair<std::string, const google::protobuf::Message*>>& members) {
  std::string out = Print(head);
  out.pop_back();  // the closing brace
  bool empty = out == "{";
  for (const auto& [key, message] : members) {
    if (key.empty()) throw std::invalid_argument("JSON member name is empty");
    for (char c : key)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_')
        throw std::invalid_argument("JSON member name '" + key + "' is not [A-Za-z0-9_]");
    out += (empty ? "\"" : ",\"") + key + "\":" + Print(*message);
    empty = false;
  }
  return out + "}";
}

google::protobuf::Value NumberOrNull(double v, double null_from) {
  google::protobuf::Value out;
  if (!std::isfinite(v) || v >= null_from)
    out.set_null_value(google::protobuf::NULL_VALUE);
  else
    out.set_number_value(v);
  return out;
}

double Significant(double v, int digits) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return std::strtod(b, nullptr);
}

double Fixed(double v, int decimals) {
  if (!std::isfinite(v) || std::abs(v) >= 1e15) return v;
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return std::strtod(b, nullptr);
}

google::protobuf::Value Null() {
  google::protobuf::Value out;
  out.set_null_value(google::protobuf::NULL_VALUE);
  return out;
}

google::protobuf::Value Bool(bool b) {
  google::protobuf::Value out;
  out.set_bool_value(b);
  return out;
}

}  // namespace morphd::json
