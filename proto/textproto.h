// Configuration files and flags. Configs are protobuf messages (proto2, documented defaults in
// the .proto), read from text-format files; every scalar field can be overridden by a flag of
// its dotted name: `--scheduler.max_batch=64`, `--log.level debug`, `--verbose` (bool).
// Errors are thrown as ConfigError, naming the file, line and field that was wrong.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace google::protobuf {
class Message;
}

namespace morphd {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Parses text-format `text` into `msg` (merged over what it holds). `source_name` names the
// input in errors, e.g. "server.txtpb:12:5: unknown field 'max_batc'". Throws ConfigError.
void ParseTextProto(std::string_view text, std::string_view source_name,
                    google::protobuf::Message* msg);

// Reads and parses a text-format file. Throws ConfigError (missing file, syntax, bad field).
void LoadTextProtoFile(const std::string& path, google::protobuf::Message* msg);

// Writes `msg` as text format (every set field; defaults are not printed).
std::string ToTextProto(const google::protobuf::Message& msg);

// Sets one field by dotted path from its text value, e.g. ("scheduler.max_batch", "64").
// Throws ConfigError naming the flag when the field does not exist or the value does not parse.
void SetFieldFromString(google::protobuf::Message* msg, std::string_view path,
                        std::string_view value);

// Consumes `--a.b=value`, `--a.b value` and bare `--flag` (bools) from `args` for every flag
// that names a field of `msg`; returns the arguments it did not consume, in order. A flag that
// names no field is an error unless it is in `passthrough` (flag names without dashes). Dashes
// in a flag's name read as underscores: `--max-batch` is `--max_batch`.
std::vector<std::string> ApplyFlagOverrides(google::protobuf::Message* msg,
                                            const std::vector<std::string>& args,
                                            const std::vector<std::string>& passthrough = {});
// The same over several messages: each flag sets the field of the first message that has it
// (null entries are skipped).
std::vector<std::string> ApplyFlagOverrides(const std::vector<google::protobuf::Message*>& msgs,
                                            const std::vector<std::string>& args,
                                            const std::vector<std::string>& passthrough = {});

// One line per scalar field: "--path (type, default X): comment" for --help output.
std::string DescribeFlags(const google::protobuf::Message& msg);

}  // namespace morphd
