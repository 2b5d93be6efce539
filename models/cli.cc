#include "models/cli.h"

#include <algorithm>
#include <cstdio>
#include <exception>
#include <map>
#include <set>
#include <utility>

#include <fmt/format.h>

#include "models/model_file.h"
#include "models/policy.h"
#include "models/trainer.h"
#include "proto/cli.pb.h"
#include "proto/dataset_file.h"
#include "proto/gait.h"
#include "proto/logging.h"
#include "proto/textproto.h"

namespace morphd::models {

std::vector<ExcludedCell> ParseExclude(const std::string& list) {
  std::vector<ExcludedCell> out;
  for (const std::string& item : cli::SplitList(list)) {
    const size_t colon = item.find(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == item.size() ||
        item.find(':', colon + 1) != std::string::npos)
      throw ConfigError("--exclude: '" + item + "' is not robot:gait (e.g. stoch4:trot)");
    const std::string robot = item.substr(0, colon), gait = item.substr(colon + 1);
    const auto g = GaitFromName(gait);
    if (!g)
      throw ConfigError("--exclude " + item + ": unknown gait '" + gait +
                        "' (known: trot, pronk, bound, pace)");
    const ExcludedCell cell{robot, static_cast<uint32_t>(*g)};
    if (std::find(out.begin(), out.end(), cell) != out.end())
      throw ConfigError("--exclude: " + item + " is given twice");
    out.push_back(cell);
  }
  return out;
}

std::string ExcludedCell::name() const {
  return robot + ":" + std::string(GaitName(static_cast<Gait>(gait)));
}

namespace {

int RunTrain(const std::vector<std::string>& args) {
  proto::TrainCommand cmd;
  proto::TrainFlags flags;
  const cli::VerbUsage usage{
      "train", "(--data FILE | --synthetic N) --out MODEL [flags]",
      "  Trains the MorphDLoco policy (DDPM, or --bc for the behaviour-cloning baseline) and\n"
      "  writes a model file (models/model_file.h). --data reads an expert dataset file\n"
      "  (proto/dataset_file.h, written by `morphd collect`). --synthetic N trains on N samples\n"
      "  of a made-up function of the inputs (models/trainer.h SyntheticData): test data only,\n"
      "  it does not make a walking policy. Progress (loss, samples/s, ETA) is logged.\n"
      "  --exclude robot:gait,... leaves those cells of --data out (a zero-shot model).\n"};
  if (auto rc = cli::ParseVerbArgs(usage, args, &cmd, &flags)) return *rc;
  try {
    if (cmd.out().empty()) {
      std::fprintf(stderr, "morphd train: --out MODEL is required\n");
      return 2;
    }
    if (cmd.data().empty() == (cmd.synthetic() <= 0)) {
      std::fprintf(stderr, "morphd train: give exactly one of --data FILE or --synthetic N\n");
      return 2;
    }
    const std::vector<ExcludedCell> exclude = ParseExclude(flags.exclude());
    if (!exclude.empty() && cmd.data().empty()) {
      std::fprintf(stderr, "morphd train: --exclude needs --data (a dataset with robot and gait tags)\n");
      return 2;
    }
    auto log = log::Get("train");
    TrainData data;
    std::string source;
    if (!cmd.data().empty()) {
      dataset::Reader reader(cmd.data());
      std::vector<dataset::Sample> chunk;
      std::vector<dataset::Sample> all;
      std::set<std::string> robots_seen;
      std::map<ExcludedCell, uint64_t> left_out;
      while (reader.NextChunk(&chunk)) {
        for (auto& s : chunk) {
          robots_seen.insert(s.robot);
          const ExcludedCell cell{s.robot, s.gait};
          if (std::find(exclude.begin(), exclude.end(), cell) != exclude.end()) {
            ++left_out[cell];
            continue;
          }
          if (cmd.max_samples() > 0 && static_cast<int64_t>(all.size()) >= cmd.max_samples()) continue;
          all.push_back(std::move(s));
        }
      }
      std::string excluded_note;
      for (const ExcludedCell& cell : exclude) {
        if (!robots_seen.count(cell.robot)) {
          std::string known;
          for (const auto& r : robots_seen) known += (known.empty() ? "" : ", ") + r;
          throw ConfigError("--exclude " + cell.name() + ": unknown robot '" + cell.robot +
                            "' (" + cmd.data() + " has: " + known + ")");
        }
        if (!left_out.count(cell))
          throw ConfigError("--exclude " + cell.name() + ": " + cmd.data() + " has no " +
                            cell.name() + " samples to leave out");
        log->info("--exclude {}: left out {} samples", cell.name(), left_out[cell]);
        excluded_note += fmt::format("{}{} ({} samples)", excluded_note.empty() ? "" : ", ",
                                     cell.name(), left_out[cell]);
      }
      const int D = obs::kHistoryDim + obs::kProfileDim + obs::kCommandDim + obs::kGaitDim;
      data.inputs.resize(D, static_cast<Eigen::Index>(all.size()));
      data.actions.resize(obs::kActionDim, static_cast<Eigen::Index>(all.size()));
      for (size_t j = 0; j < all.size(); ++j) {
        int o = 0;
        const auto& in = all[j].input;
        for (float v : in.history) data.inputs(o++, j) = v;
        for (float v : in.profile) data.inputs(o++, j) = v;
        for (float v : in.command) data.inputs(o++, j) = v;
        for (float v : in.gait) data.inputs(o++, j) = v;
        for (int i = 0; i < obs::kActionDim; ++i) data.actions(i, j) = all[j].action[i];
      }
      source = cmd.data();
      if (!excluded_note.empty()) source += " excluding " + excluded_note;
      log->info("read {} samples from {}", data.size(), cmd.data());
    } else {
      data = SyntheticData(cmd.synthetic(), cmd.train().seed(), cmd.synthetic_bimodal());
      source = "synthetic";
      log->info("made {} synthetic samples (test data, not a locomotion dataset)", data.size());
    }
    proto::ModelArchitecture arch = cmd.arch();
    if (cmd.bc()) arch.set_diffusion(false);
    Trainer trainer(arch, cmd.schedule(), cmd.train(), std::move(data));
    std::string warm_note;
    if (!cmd.init().empty()) {
      const proto::ModelFile init = LoadModelFile(cmd.init());
      warm_note = ", warm-started from " + Policy::FromModelFile(init)->identity() + " (" +
                  std::to_string(init.provenance().train_steps()) + " steps)";
      if (cmd.resume().empty()) {
        trainer.WarmStart(init);
        log->info("warm start from {}: {}", cmd.init(), warm_note.substr(2));
      }
    }
    if (!cmd.resume().empty()) {
      trainer.Resume(cmd.resume());
      log->info("resumed from {} at step {}", cmd.resume(), trainer.step());
    }
    trainer.Run();
    proto::ModelFile f = trainer.Export();
    f.mutable_provenance()->set_note("trained on " + source + warm_note);
    SaveModelFile(cmd.out(), f);
    auto policy = Policy::FromModelFile(f);
    std::printf("wrote %s: %s, %lld steps, train loss %.5f, validation loss %.5f\n",
                cmd.out().c_str(), policy->identity().c_str(),
                static_cast<long long>(f.provenance().train_steps()), f.provenance().train_loss(),
                f.provenance().val_loss());
    return 0;
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "morphd train: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd train: %s\n", e.what());
    return 1;
  }
}

}  // namespace

std::vector<cli::Verb> ModelVerbs() {
  return {{"train", "train the policy (DDPM or --bc) on a dataset file, write a model file", RunTrain}};
}

std::vector<cli::Verb> ModelBenches() {
  return {{"policy", "policy inference (B = 1..256) and training throughput vs Eigen GEMM",
           RunPolicyBench}};
}

}  // namespace morphd::models
