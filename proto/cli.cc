#include "proto/cli.h"

#include <google/protobuf/message.h>

#include <cstdio>

#include "proto/textproto.h"

namespace morphd::cli {

int UsageError(const VerbUsage& usage, const std::string& message) {
  std::fprintf(stderr, "%s: %s\n", usage.name().c_str(), message.c_str());
  return 2;
}

std::optional<int> ParseVerbArgs(const VerbUsage& usage, const std::vector<std::string>& args,
                                 google::protobuf::Message* config,
                                 google::protobuf::Message* local) {
  if (WantsHelp(args)) {
    std::printf("usage: %s %s\n%s\nflags:\n", usage.name().c_str(), usage.synopsis.c_str(),
                usage.description.c_str());
    if (config != nullptr)
      std::printf("  --config FILE: a text-format %s merged under the flags\n",
                  config->GetDescriptor()->full_name().c_str());
    if (local != nullptr) std::printf("%s", DescribeFlags(*local).c_str());
    if (config != nullptr) std::printf("%s", DescribeFlags(*config).c_str());
    return 0;
  }
  try {
    // The config files first (in the order given), then every flag over them.
    std::vector<std::string> flags;
    for (size_t i = 0; i < args.size(); ++i) {
      std::string path;
      if (args[i] == "--config") {
        if (i + 1 >= args.size()) throw ConfigError("flag --config needs a value");
        path = args[++i];
      } else if (args[i].rfind("--config=", 0) == 0) {
        path = args[i].substr(9);
      } else {
        flags.push_back(args[i]);
        continue;
      }
      if (config == nullptr) throw ConfigError("takes no --config file (see --help)");
      LoadTextProtoFile(path, config);
    }
    const std::vector<std::string> rest = ApplyFlagOverrides({local, config}, flags);
    if (!rest.empty())
      throw ConfigError("unexpected argument '" + rest.front() + "' (see --help)");
  } catch (const ConfigError& e) {
    return UsageError(usage, e.what());
  }
  return std::nullopt;
}

}  // namespace morphd::cli
