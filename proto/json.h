// Results as JSON: a result message (proto/results.proto) printed by protobuf's JSON printer
// with the .proto field names and every field printed, also at its default, so that each JSON
// file has a schema, its keys never come and go with the values, and its strings are escaped.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <google/protobuf/struct.pb.h>

namespace google::protobuf {
class Message;
}

namespace morphd::json {

// One line of JSON (no trailing newline). Throws std::runtime_error if protobuf refuses.
std::string Print(const google::protobuf::Message& m);

// `head`'s JSON object with more members after its own fields: {"a":..,"key":{..}}, for a
// result whose keys are data (the server bench's per-sampler "ddpm60", "ddim10"). Each key
// must be a plain name ([A-Za-z0-9_]); throws std::invalid_argument otherwise.
std::string PrintWithMembers(
    const google::protobuf::Message& head,
    const std::vector<std::pair<std::string, const google::protobuf::Message*>>& members);

// A number, or null when `v` is not finite or >= `null_from` (a latency among the
// never-answered).
google::protobuf::Value NumberOrNull(double v, double null_from = 1e300);
// `v` rounded to `digits` significant digits (printf %.Ng) or to `decimals` after the point
// (%.Nf): the precision a figure is worth, so that the JSON does not print 17 digits of noise.
double Significant(double v, int digits);
double Fixed(double v, int decimals);
// A JSON null.
google::protobuf::Value Null();
// A JSON true/false.
google::protobuf::Value Bool(bool b);

}  // namespace morphd::json
