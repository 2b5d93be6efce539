// `morphd train` end to end in-process: a small dataset file written with proto/dataset_file.h,
// trained for a few steps, the model file loaded back and sampled.
#include "models/cli.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "models/policy.h"
#include "proto/dataset_file.h"
#include "tests/models/test_inputs.h"
#include "tests/support/log_checked_test.h"

namespace morphd::models {
namespace {

using CliTest = morphd::testing::LogCheckedTest;

int Train(const std::vector<std::string>& args) {
  for (const auto& v : ModelVerbs())
    if (v.name == "train") return v.run(args);
  return -1;
}

TEST_F(CliTest, TrainsFromDatasetFile) {
  const std::string data = ::testing::TempDir() + "/morphd_cli.dataset";
  const std::string model = ::testing::TempDir() + "/morphd_cli.model";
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
  std::filesystem::remove(data);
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
