// The `morphd` command line: one binary, one verb per job. Each module exposes a function that
// returns its verbs; sim/cli/main.cc lists them. A verb gets its arguments after the verb name
// and returns the process exit code (0 ok, 1 failure, 2 bad usage).
#pragma once

#include <functional>
#include <sstream>
#include <string>
#include <vector>

namespace morphd::cli {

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
