// `morphd train` end to end in-process: a small dataset file written with proto/dataset_file.h,
// trained for a few steps, the model file loaded back and sampled.
#include "models/cli.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "models/policy.h"
#include "proto/dataset_file.h"
#include "proto/gait.h"
#include "tests/models/test_inputs.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/temp_path.h"

namespace morphd::models {
namespace {

using CliTest = morphd::testing::LogCheckedTest;

int Train(const std::vector<std::string>& args) {
  for (const auto& v : ModelVerbs())
    if (v.name == "train") return v.run(args);
  return -1;
}

TEST_F(CliTest, TrainsFromDatasetFile) {
  const std::string data = morphd::testing::TempPath("morphd_cli.dataset");
  const std::string model = morphd::testing::TempPath("morphd_cli.model");
  std::filesystem::remove(data);
  {
    dataset::Writer w(data, dataset::Writer::Mode::kTruncate, "cli test", 64);
    for (int i = 0; i < 300; ++i) {
      dataset::Sample s;
      s.input = testing::RandomInput(i, i % 3);
      for (int j = 0; j < 12; ++j) s.action[j] = 0.1f * s.input.command[0] + 0.01f * j;
      s.robot = "go1";
      w.Add(s);
    }
  }
  ASSERT_EQ(Train({"--data", data, "--out", model, "--train.steps", "4", "--train.batch", "32",
                   "--arch.mlp_width", "32", "--arch.mlp_layers", "3", "--train.log_every", "2"}),
            0);
  EXPECT_TRUE(Logged("read 300 samples"));
  auto p = Policy::LoadFile(model);
  EXPECT_EQ(p->meta().provenance().train_steps(), 4);
  EXPECT_THAT(p->meta().provenance().note(), ::testing::HasSubstr(data));
  Workspace ws(*p, 1);
  std::array<float, 12> a{};
  EXPECT_TRUE(Sample(*p, ws, testing::RandomInput(1), SampleOptions{}, a));
  // BC through the same verb and file format.
  ASSERT_EQ(Train({"--synthetic", "200", "--bc", "--out", model, "--train.steps", "2",
                   "--train.batch", "16", "--arch.mlp_width", "16", "--arch.mlp_layers", "2"}),
            0);
  EXPECT_FALSE(Policy::LoadFile(model)->is_diffusion());
  // --init: a fine-tuning run from the first model, named in the new one's provenance; a model
  // of another architecture is refused by name (exit 1, nothing written).
  const std::string tuned = morphd::testing::TempPath("morphd_cli_tuned.model");
  std::filesystem::remove(tuned);
  const std::vector<std::string> small = {"--data", data, "--train.steps", "4", "--train.batch",
                                          "32", "--arch.mlp_width", "32", "--arch.mlp_layers", "3"};
  ASSERT_EQ(Train([&] { auto a = small; a.insert(a.end(), {"--out", model}); return a; }()), 0);
  const std::string first = Policy::LoadFile(model)->identity();
  ASSERT_EQ(Train([&] {
              auto a = small;
              a.insert(a.end(), {"--out", tuned, "--init", model});
              return a;
            }()),
            0);
  EXPECT_TRUE(Logged("warm start from"));
  EXPECT_THAT(Policy::LoadFile(tuned)->meta().provenance().note(),
              ::testing::HasSubstr("warm-started from " + first + " (4 steps)"));
  std::filesystem::remove(tuned);
  EXPECT_EQ(Train({"--data", data, "--out", tuned, "--train.steps", "2", "--init", model,
                   "--arch.mlp_width", "16", "--arch.mlp_layers", "3"}),
            1);
  EXPECT_FALSE(std::filesystem::exists(tuned));
  std::filesystem::remove(data);
  std::filesystem::remove(model);
}

// `args` plus a training run of 2 steps on a tiny network, writing `model`.
std::vector<std::string> Tiny(std::vector<std::string> args, const std::string& model) {
  for (const char* a : {"--train.steps", "2", "--train.batch", "16", "--arch.mlp_width", "16",
                        "--arch.mlp_layers", "2", "--out"})
    args.push_back(a);
  args.push_back(model);
  return args;
}

// Samples of go1 trot, stoch4 trot and stoch4 pace (100 each) in one dataset file.
void WriteTaggedDataset(const std::string& path) {
  std::filesystem::remove(path);
  dataset::Writer w(path, dataset::Writer::Mode::kTruncate, "exclude test", 64);
  const std::pair<const char*, Gait> cells[] = {
      {"go1", Gait::kTrot}, {"stoch4", Gait::kTrot}, {"stoch4", Gait::kPace}};
  int i = 0;
  for (const auto& [robot, gait] : cells)
    for (int k = 0; k < 100; ++k, ++i) {
      dataset::Sample s;
      s.input = testing::RandomInput(i, i % 3);
      for (int j = 0; j < 12; ++j) s.action[j] = 0.1f * s.input.command[0] + 0.01f * j;
      s.robot = robot;
      s.robot_index = std::string(robot) == "go1" ? 0 : 1;
      s.gait = static_cast<uint32_t>(gait);
      w.Add(s);
    }
}

TEST_F(CliTest, ExcludeLeavesOutRobotGaitCells) {
  const std::string data = morphd::testing::TempPath("morphd_cli_exclude.dataset");
  const std::string model = morphd::testing::TempPath("morphd_cli_exclude.model");
  WriteTaggedDataset(data);
  auto with = [&](std::vector<std::string> a) { return Tiny(std::move(a), model); };
  ASSERT_EQ(Train(with({"--data", data, "--exclude", "stoch4:trot"})), 0);
  EXPECT_TRUE(Logged("--exclude stoch4:trot: left out 100 samples"));
  EXPECT_TRUE(Logged("read 200 samples"));
  EXPECT_THAT(Policy::LoadFile(model)->meta().provenance().note(),
              ::testing::HasSubstr("excluding stoch4:trot (100 samples)"));
  // Two cells, and --max_samples counts what is kept.
  ASSERT_EQ(Train(with({"--data", data, "--exclude=go1:trot,stoch4:pace", "--max_samples", "50"})), 0);
  EXPECT_TRUE(Logged("--exclude go1:trot: left out 100 samples"));
  EXPECT_TRUE(Logged("--exclude stoch4:pace: left out 100 samples"));
  EXPECT_TRUE(Logged("read 50 samples"));

  // Bad cells are usage errors naming what is wrong.
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(Train(with({"--data", data, "--exclude", "stoch9:trot"})), 2);
  EXPECT_EQ(Train(with({"--data", data, "--exclude", "stoch4:gallop"})), 2);
  EXPECT_EQ(Train(with({"--data", data, "--exclude", "stoch4"})), 2);
  EXPECT_EQ(Train(with({"--data", data, "--exclude", "go1:pace"})), 2);  // no such samples
  EXPECT_EQ(Train(with({"--data", data, "--exclude", "go1:trot,go1:trot"})), 2);
  EXPECT_EQ(Train(with({"--synthetic", "100", "--exclude", "go1:trot"})), 2);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(err, ::testing::HasSubstr("unknown robot 'stoch9'"));
  EXPECT_THAT(err, ::testing::HasSubstr("has: go1, stoch4"));
  EXPECT_THAT(err, ::testing::HasSubstr("unknown gait 'gallop'"));
  EXPECT_THAT(err, ::testing::HasSubstr("'stoch4' is not robot:gait or robot:gait:terrain"));
  EXPECT_THAT(err, ::testing::HasSubstr("has no go1:pace samples"));
  EXPECT_THAT(err, ::testing::HasSubstr("go1:trot is given twice"));
  EXPECT_THAT(err, ::testing::HasSubstr("--exclude needs --data"));
  std::filesystem::remove(data);
  std::filesystem::remove(model);
}

int Dataset(const std::vector<std::string>& args) {
  for (const auto& v : ModelVerbs())
    if (v.name == "dataset") return v.run(args);
  return -1;
}

// Stoch 4 pace on flat ground, 12 degrees up and 12 down (50 samples each).
void WriteSlopedDataset(const std::string& path) {
  std::filesystem::remove(path);
  dataset::Writer w(path, dataset::Writer::Mode::kTruncate, "terrain test", 64);
  int i = 0;
  for (float slope : {0.f, 12.f, -12.f})
    for (int k = 0; k < 50; ++k, ++i) {
      dataset::Sample s;
      s.input = testing::RandomInput(i, i % 3);
      s.action[0] = slope;
      s.robot = "stoch4";
      s.gait = static_cast<uint32_t>(Gait::kPace);
      s.slope_deg = slope;
      w.Add(s);
    }
}

TEST_F(CliTest, DatasetCountsCellsAndCopiesWithoutATerrain) {
  const std::string data = morphd::testing::TempPath("morphd_cli_terrain.dataset");
  const std::string copy = morphd::testing::TempPath("morphd_cli_terrain_copy.dataset");
  WriteSlopedDataset(data);
  std::filesystem::remove(copy);

  ::testing::internal::CaptureStdout();
  ASSERT_EQ(Dataset({"--in", data}), 0);
  EXPECT_THAT(::testing::internal::GetCapturedStdout(),
              ::testing::HasSubstr(R"("samples":150,"excluded":{},"cells":{"stoch4/pace":)"
                                   R"({"downhill":50,"flat":50,"uphill":50}})"));

  ::testing::internal::CaptureStdout();
  ASSERT_EQ(Dataset({"--in", data, "--out", copy, "--exclude", "stoch4:pace:uphill"}), 0);
  EXPECT_THAT(::testing::internal::GetCapturedStdout(),
              ::testing::HasSubstr(R"("samples":100,"excluded":{"stoch4:pace:uphill":50},)"
                                   R"("cells":{"stoch4/pace":{"downhill":50,"flat":50}})"));
  {
    dataset::Reader r(copy);
    EXPECT_THAT(r.header().description(),
                ::testing::HasSubstr("terrain test; excluding stoch4:pace:uphill"));
    const auto all = r.ReadAll();
    ASSERT_EQ(all.size(), 100u);
    for (const auto& s : all) {
      EXPECT_LT(s.slope_deg, 5.f);
      EXPECT_EQ(s.action[0], s.slope_deg);  // the samples themselves, unchanged
    }
  }
  EXPECT_FALSE(std::filesystem::exists(copy + ".tmp"));

  // train --exclude takes the same cells: the two sloped terrains leave the flat 50.
  const std::string model = morphd::testing::TempPath("morphd_cli_terrain.model");
  ASSERT_EQ(Train(Tiny({"--data", data, "--exclude", "stoch4:pace:uphill,stoch4:pace:downhill"}, model)), 0);
  EXPECT_TRUE(Logged("--exclude stoch4:pace:downhill: left out 50 samples"));
  EXPECT_TRUE(Logged("read 50 samples"));
  // Overlapping cells: the uphill samples leave once, counted under both.
  ASSERT_EQ(Train(Tiny({"--data", data, "--exclude", "stoch4:pace:uphill,stoch4:pace:slope"}, model)), 0);
  EXPECT_TRUE(Logged("--exclude stoch4:pace:uphill: left out 50 samples"));
  EXPECT_TRUE(Logged("--exclude stoch4:pace:slope: left out 100 samples"));

  // Bad usage: refused with a message naming what is wrong, nothing written.
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(Dataset({"--in", data, "--out", copy}), 2);  // the copy exists
  const std::string other = morphd::testing::TempPath("morphd_cli_terrain_other.dataset");
  std::filesystem::remove(other);
  EXPECT_EQ(Dataset({"--in", data, "--out", other, "--exclude", "stoch4:pace:steep"}), 2);
  EXPECT_EQ(Dataset({"--in", data, "--out", other, "--exclude", "stoch4::pace"}), 2);
  EXPECT_EQ(Dataset({"--in", data, "--out", other, "--exclude", "stoch4:trot:flat"}), 2);
  EXPECT_EQ(Dataset({"--in", data, "--exclude", "stoch4:pace:flat"}), 2);  // no --out
  EXPECT_EQ(Dataset({"--out", other}), 2);                                  // no --in
  EXPECT_EQ(Dataset({"--in", "/nonexistent.dataset"}), 1);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(err, ::testing::HasSubstr("exists"));
  EXPECT_THAT(err, ::testing::HasSubstr("unknown terrain 'steep' (known: flat, slope, uphill, downhill)"));
  EXPECT_THAT(err, ::testing::HasSubstr("'stoch4::pace' is not robot:gait or robot:gait:terrain"));
  EXPECT_THAT(err, ::testing::HasSubstr("has no stoch4:trot:flat samples"));
  EXPECT_THAT(err, ::testing::HasSubstr("--exclude needs --out"));
  EXPECT_FALSE(std::filesystem::exists(other));
  EXPECT_FALSE(std::filesystem::exists(other + ".tmp"));
  std::filesystem::remove(data);
  std::filesystem::remove(copy);
  std::filesystem::remove(model);
}

TEST_F(CliTest, RefusesBadUsage) {
  EXPECT_EQ(Train({"--out", "x.model"}), 2);               // neither --data nor --synthetic
  EXPECT_EQ(Train({"--synthetic", "10"}), 2);              // no --out
  EXPECT_EQ(Train({"--synthetic", "10", "--out", "x", "--no-such-flag", "1"}), 2);
  EXPECT_EQ(Train({"--data", "/nonexistent.dataset", "--out", "x"}), 1);
}

}  // namespace
}  // namespace morphd::models
