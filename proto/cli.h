// The `morphd` command line: one binary, one verb per job. Each module exposes a function that
// returns its verbs; app/verbs.cc lists them. A verb gets its arguments after the verb name
// and returns the process exit code (0 ok, 1 failure, 2 bad usage).
//
// Every verb declares its flags once, as the fields of proto messages (their comments are the
// help text, their defaults the defaults), and parses them with ParseVerbArgs: the same
// spelling rules, `--config FILE`, `--help` and error messages for every verb.
#pragma once

#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace google::protobuf {
class Message;
}

namespace morphd::cli {

// What `morphd <verb> --help` prints above the flags.
struct VerbUsage {
  std::string verb;         // "serve", "bench policy"
  std::string synopsis;     // after "usage: morphd <verb> ", e.g. "[--config FILE] [flags]"
  std::string description;  // what the verb does, a few lines (each ends with a newline)
  std::string program = "morphd";  // the binary ("morphd-robot" names its own, verb "")
  std::string name() const { return verb.empty() ? program : program + " " + verb; }
};

// Parses the arguments of one verb:
//   --help / -h          prints the usage, the description and every flag with its type,
//                        default and comment (those of `local`, then of `config`); returns 0;
//   --config FILE        (or --config=FILE) a text-format file merged into `config`, before any
//                        flag, in the order given; refused when `config` is null;
//   --a.b=value, --a.b value, --flag (a bool)
//                        sets the field of `local` when it has one of that name, else of
//                        `config`; dashes in names read as underscores (--max-batch).
// Anything else (an unknown flag, a value that does not parse, a stray argument) prints
// "<program> <verb>: <what was wrong>" to stderr and returns 2. Returns std::nullopt when the verb
// should run. `local` holds the verb's own flags, `config` what a config file may also set;
// either may be null.
std::optional<int> ParseVerbArgs(const VerbUsage& usage, const std::vector<std::string>& args,
                                 google::protobuf::Message* config,
                                 google::protobuf::Message* local = nullptr);

// Prints "<program> <verb>: <message>" to stderr and returns 2: a bad flag value found after
// parsing (a range, a combination), with the same form as ParseVerbArgs' errors.
int UsageError(const VerbUsage& usage, const std::string& message);

struct Verb {
  std::string name;     // "serve"
  std::string summary;  // one line for `morphd --help`
  std::function<int(const std::vector<std::string>& args)> run;
};

// "go1,,stoch5" -> {"go1", "stoch5"}: the comma lists of flags like --robots and --gaits.
inline std::vector<std::string> SplitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

inline bool WantsHelp(const std::vector<std::string>& args) {
  for (const auto& a : args)
    if (a == "--help" || a == "-h") return true;
  return false;
}

}  // namespace morphd::cli
