#include "app/verbs.h"

#include <google/protobuf/stubs/common.h>
#include <spdlog/version.h>

#include <Eigen/Core>
#include <cstdio>
#include <string>

#include "models/cli.h"
#include "models/kernels.h"
#include "proto/observation.h"
#include "proto/version.h"
#include "sim/bridge/cli.h"
#include "app/demo.h"
#include "app/drill.h"
#include "server/cli.h"
#include "app/loadgen_cli.h"
#include "sim/farm/farm_cli.h"
#include "sim/world/cli.h"
#include "app/eval_cli.h"
#include "app/report.h"
#include "sim/experts/cli.h"

namespace morphd::app {

using cli::Verb;
using cli::WantsHelp;

namespace {

int RunVersion(const std::vector<std::string>& args) {
  if (WantsHelp(args)) {
    std::printf("usage: morphd version\n  Prints the version, source revision and the versions "
                "of the libraries morphd was built with.\n");
    return 0;
  }
  std::printf("morphd %s\nsource revision %s\nobservation layout v%d (%d-step history of %d, "
              "action %d)\nprotobuf %s, Eigen %d.%d.%d, spdlog %d.%d.%d\n",
              kVersion, kSourceRevision, obs::kLayoutVersion, obs::kHistoryLength, obs::kStepDim,
              obs::kActionDim,
              google::protobuf::internal::VersionString(GOOGLE_PROTOBUF_VERSION).c_str(),
              EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION, SPDLOG_VER_MAJOR,
              SPDLOG_VER_MINOR, SPDLOG_VER_PATCH);
  std::printf("policy kernels: %s\n", models::kernels::Describe().c_str());
  return 0;
}

// Benchmarks, one per module: `morphd bench <target> [--json out.json]`. Each prints JSON with
// its figures beside a baseline measured in the same run. Modules add their target here.
std::vector<Verb> AllBenches() {
  std::vector<Verb> benches;
  for (auto& b : ServerBenches()) benches.push_back(std::move(b));
  for (auto& b : sim::SimBenches()) benches.push_back(std::move(b));
  for (auto& b : models::ModelBenches()) benches.push_back(std::move(b));
  return benches;
}

int RunBench(const std::vector<std::string>& args) {
  const std::vector<Verb> benches = AllBenches();
  if (args.empty() || args[0] == "--help" || args[0] == "-h") {
    std::printf("usage: morphd bench <target> [--json out.json] [target flags]\n\ntargets:\n");
    for (const auto& b : benches) std::printf("  %-10s %s\n", b.name.c_str(), b.summary.c_str());
    if (benches.empty()) std::printf("  (none in this build)\n");
    return args.empty() ? 2 : 0;
  }
  for (const auto& b : benches)
    if (b.name == args[0]) return b.run(std::vector<std::string>(args.begin() + 1, args.end()));
  std::fprintf(stderr, "morphd bench: unknown target '%s' (morphd bench --help lists them)\n",
               args[0].c_str());
  return 2;
}

}  // namespace

std::vector<Verb> AllVerbs() {
  std::vector<Verb> verbs;
  // Module verbs are appended here as they land (serve, train, sim, collect, eval, bench, ...).
  for (auto& v : sim::BridgeVerbs()) verbs.push_back(std::move(v));
  for (auto& v : server::ServerVerbs()) verbs.push_back(std::move(v));
  for (auto& v : LoadgenVerbs()) verbs.push_back(std::move(v));
  for (auto& v : farm::FarmVerbs()) verbs.push_back(std::move(v));
  for (auto& v : DrillVerbs()) verbs.push_back(std::move(v));
  for (auto& v : sim::SimVerbs()) verbs.push_back(std::move(v));
  for (auto& v : EvalVerbs()) verbs.push_back(std::move(v));
  for (auto& v : ReportVerbs()) verbs.push_back(std::move(v));
  for (auto& v : experts::ExpertVerbs()) verbs.push_back(std::move(v));
  verbs.push_back({"bench", "run a benchmark (morphd bench --help lists the targets)", RunBench});
  verbs.push_back({"demo", "run the end-to-end demo on the shipped policy", RunDemo});
  for (auto& v : models::ModelVerbs()) verbs.push_back(std::move(v));
  verbs.push_back({"version", "print the version, source revision and library versions", RunVersion});
  return verbs;
}

}  // namespace morphd::app
