#include "models/cli.h"

#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <functional>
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
#include "proto/terrain.h"
#include "proto/textproto.h"

namespace morphd::models {

namespace {

// The terrains a cell may name: proto/terrain.h's three, and "slope" for uphill or downhill.
constexpr const char* kTerrains[] = {"flat", "slope", "uphill", "downhill"};

}  // namespace

std::vector<ExcludedCell> ParseExclude(const std::string& list) {
  std::vector<ExcludedCell> out;
  for (const std::string& item : cli::SplitList(list)) {
    std::vector<std::string> parts;  // empty parts kept: "stoch4::pace" is refused
    for (size_t from = 0;;) {
      const size_t colon = item.find(':', from);
      parts.push_back(item.substr(from, colon - from));
      if (colon == std::string::npos) break;
      from = colon + 1;
    }
    const bool empty_part =
        std::any_of(parts.begin(), parts.end(), [](const std::string& p) { return p.empty(); });
    if (parts.size() < 2 || parts.size() > 3 || empty_part)
      throw ConfigError("--exclude: '" + item +
                        "' is not robot:gait or robot:gait:terrain (e.g. stoch4:trot, "
                        "stoch4:pace:uphill)");
    const auto g = GaitFromName(parts[1]);
    if (!g)
      throw ConfigError("--exclude " + item + ": unknown gait '" + parts[1] +
                        "' (known: trot, pronk, bound, pace)");
    ExcludedCell cell{parts[0], static_cast<uint32_t>(*g), parts.size() == 3 ? parts[2] : ""};
    if (!cell.terrain.empty() &&
        std::find(std::begin(kTerrains), std::end(kTerrains), cell.terrain) == std::end(kTerrains))
      throw ConfigError("--exclude " + item + ": unknown terrain '" + cell.terrain +
                        "' (known: flat, slope, uphill, downhill)");
    if (std::find(out.begin(), out.end(), cell) != out.end())
      throw ConfigError("--exclude: " + item + " is given twice");
    out.push_back(cell);
  }
  return out;
}

std::string ExcludedCell::name() const {
  return robot + ":" + std::string(GaitName(static_cast<Gait>(gait))) +
         (terrain.empty() ? "" : ":" + terrain);
}

bool ExcludedCell::Matches(const std::string& sample_robot, uint32_t sample_gait,
                           float slope_deg) const {
  if (sample_robot != robot || sample_gait != gait) return false;
  if (terrain.empty()) return true;
  const Terrain t = TerrainOf(slope_deg);
  if (terrain == "slope") return t != Terrain::kFlat;
  return terrain == TerrainName(t);
}

namespace {

// The samples of `path` outside `exclude`, one chunk at a time to `keep`; then checks that each
// excluded cell names a robot of the file and left something out. Returns the count left out
// per cell (a sample two cells match counts under both). Throws ConfigError for a cell that matched nothing, DatasetError for a bad file.
std::map<ExcludedCell, uint64_t> FilterDataset(const std::string& path,
                                               const std::vector<ExcludedCell>& exclude,
                                               const std::function<void(dataset::Sample&&)>& keep) {
  dataset::Reader reader(path);
  std::vector<dataset::Sample> chunk;
  std::set<std::string> robots_seen;
  std::map<ExcludedCell, uint64_t> left_out;
  while (reader.NextChunk(&chunk)) {
    for (auto& s : chunk) {
      robots_seen.insert(s.robot);
      bool excluded = false;  // a sample two cells match (stoch4:pace, stoch4:pace:uphill)
      for (const ExcludedCell& c : exclude)  // is left out once and counted under each
        if (c.Matches(s.robot, s.gait, s.slope_deg)) {
          ++left_out[c];
          excluded = true;
        }
      if (!excluded) keep(std::move(s));
    }
  }
  for (const ExcludedCell& cell : exclude) {
    if (!robots_seen.count(cell.robot)) {
      std::string known;
      for (const auto& r : robots_seen) known += (known.empty() ? "" : ", ") + r;
      throw ConfigError("--exclude " + cell.name() + ": unknown robot '" + cell.robot + "' (" +
                        path + " has: " + known + ")");
    }
    if (!left_out.count(cell))
      throw ConfigError("--exclude " + cell.name() + ": " + path + " has no " + cell.name() +
                        " samples to leave out");
  }
  return left_out;
}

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
      std::vector<dataset::Sample> all;
      const auto left_out = FilterDataset(cmd.data(), exclude, [&](dataset::Sample&& s) {
        if (cmd.max_samples() > 0 && static_cast<int64_t>(all.size()) >= cmd.max_samples()) return;
        all.push_back(std::move(s));
      });
      std::string excluded_note;
      for (const ExcludedCell& cell : exclude) {
        log->info("--exclude {}: left out {} samples", cell.name(), left_out.at(cell));
        excluded_note += fmt::format("{}{} ({} samples)", excluded_note.empty() ? "" : ", ",
                                     cell.name(), left_out.at(cell));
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

// Samples per robot / gait / terrain of a dataset, as JSON.
class CellCounts {
 public:
  void Add(const dataset::Sample& s) {
    ++counts_[s.robot + "/" + std::string(GaitName(static_cast<Gait>(s.gait)))]
             [TerrainName(TerrainOf(s.slope_deg))];
    ++total_;
  }
  uint64_t total() const { return total_; }
  std::string Json() const {
    std::string out = "{";
    for (const auto& [cell, by_terrain] : counts_) {
      out += fmt::format("{}\"{}\":{{", out.size() > 1 ? "," : "", cell);
      bool first = true;
      for (const auto& [terrain, n] : by_terrain) {
        out += fmt::format("{}\"{}\":{}", first ? "" : ",", terrain, n);
        first = false;
      }
      out += "}";
    }
    return out + "}";
  }

 private:
  std::map<std::string, std::map<std::string, uint64_t>> counts_;
  uint64_t total_ = 0;
};

int RunDataset(const std::vector<std::string>& args) {
  proto::DatasetFlags flags;
  const cli::VerbUsage usage{
      "dataset", "--in FILE [--out FILE --exclude robot:gait[:terrain],...]",
      "  Counts a dataset file's samples per robot, gait and terrain (flat, uphill, downhill:\n"
      "  |slope| >= 5 degrees) and prints them as JSON. With --out it writes a copy without the\n"
      "  --exclude cells (e.g. stoch4:pace:uphill, to collect that cell again), its header's\n"
      "  description saying what was left out; the copy appears only when complete.\n"};
  if (auto rc = cli::ParseVerbArgs(usage, args, &flags)) return *rc;
  try {
    if (flags.in().empty()) {
      std::fprintf(stderr, "morphd dataset: --in FILE is required\n");
      return 2;
    }
    const std::vector<ExcludedCell> exclude = ParseExclude(flags.exclude());
    if (!exclude.empty() && flags.out().empty()) {
      std::fprintf(stderr, "morphd dataset: --exclude needs --out (the copy to write)\n");
      return 2;
    }
    if (!flags.out().empty() && std::filesystem::exists(flags.out())) {
      std::fprintf(stderr, "morphd dataset: --out %s exists (remove it or name another)\n",
                   flags.out().c_str());
      return 2;
    }
    auto log = log::Get("dataset");
    CellCounts counts;
    std::map<ExcludedCell, uint64_t> left_out;
    if (flags.out().empty()) {
      FilterDataset(flags.in(), {}, [&](dataset::Sample&& s) { counts.Add(s); });
    } else {
      const std::string tmp = flags.out() + ".tmp";
      std::string description = dataset::Reader(flags.in()).header().description();
      for (const ExcludedCell& c : exclude)
        description += (c == exclude.front() ? "; excluding " : ", ") + c.name();
      try {
        {
          dataset::Writer writer(tmp, dataset::Writer::Mode::kTruncate, description);
          left_out = FilterDataset(flags.in(), exclude, [&](dataset::Sample&& s) {
            counts.Add(s);
            writer.Add(s);
          });
          writer.Close();
        }
        if (counts.total() == 0) throw ConfigError("--exclude leaves no sample of " + flags.in());
      } catch (...) {
        std::filesystem::remove(tmp);  // no half copy left behind
        throw;
      }
      std::filesystem::rename(tmp, flags.out());
      for (const ExcludedCell& c : exclude)
        log->info("--exclude {}: left out {} samples", c.name(), left_out.at(c));
    }
    std::string excluded = "{";
    for (const auto& [cell, n] : left_out)
      excluded += fmt::format("{}\"{}\":{}", excluded.size() > 1 ? "," : "", cell.name(), n);
    excluded += "}";
    std::printf("{\"in\":\"%s\",\"out\":\"%s\",\"samples\":%llu,\"excluded\":%s,\"cells\":%s}\n",
                flags.in().c_str(), flags.out().c_str(),
                static_cast<unsigned long long>(counts.total()), excluded.c_str(),
                counts.Json().c_str());
    return 0;
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "morphd dataset: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd dataset: %s\n", e.what());
    return 1;
  }
}

}  // namespace

std::vector<cli::Verb> ModelVerbs() {
  return {{"train", "train the policy (DDPM or --bc) on a dataset file, write a model file", RunTrain},
          {"dataset", "count a dataset's samples per cell, or copy it leaving cells out", RunDataset}};
}

std::vector<cli::Verb> ModelBenches() {
  return {{"policy", "policy inference (B = 1..256) and training throughput vs Eigen GEMM",
           RunPolicyBench}};
}

}  // namespace morphd::models
