// The `morphd` binary: dispatches to the verbs each module provides. sim/ sits at the top of
// the dependency graph, so this is the one place that may see every module.
#include <cstdio>
#include <string>
#include <vector>

#include "proto/cli.h"
#include "proto/version.h"
#include "app/verbs.h"

namespace {

void PrintUsage(const std::vector<morphd::cli::Verb>& verbs) {
  std::printf("morphd %s (%s): one morphology-aware diffusion locomotion policy for a fleet\n\n",
              morphd::kVersion, morphd::kSourceRevision);
  std::printf("usage: morphd <verb> [flags]    (morphd <verb> --help for its flags)\n\nverbs:\n");
  for (const auto& v : verbs) std::printf("  %-10s %s\n", v.name.c_str(), v.summary.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<morphd::cli::Verb> verbs = morphd::app::AllVerbs();
  if (argc < 2) {
    PrintUsage(verbs);
    return 2;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    PrintUsage(verbs);
    return 0;
  }
  for (const auto& v : verbs) {
    if (v.name == name) return v.run(std::vector<std::string>(argv + 2, argv + argc));
  }
  std::fprintf(stderr, "morphd: unknown verb '%s' (morphd --help lists the verbs)\n", name.c_str());
  return 2;
}
