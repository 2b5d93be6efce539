#include "models/model_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "models/policy.h"
#include "models/trainer.h"
#include "tests/models/test_inputs.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/temp_path.h"

namespace morphd::models {
namespace {

using ::testing::HasSubstr;
using ModelFileTest = morphd::testing::LogCheckedTest;

proto::ModelFile Trained() {
  proto::ModelArchitecture a;
  a.set_gru_hidden(8);
  a.set_mlp_width(32);
  a.set_mlp_layers(3);
  proto::TrainConfig c;
  c.set_batch(32);
  c.set_steps(3);
  c.set_log_every(0);
  Trainer t(a, {}, c, SyntheticData(200, 1, false));
  t.Run();
  return t.Export();
}

std::string Write(const std::string& name, const std::string& bytes) {
  const std::string path = morphd::testing::TempPath(name);
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

void ExpectRefused(const std::string& bytes, const std::string& message) {
  const std::string path = Write("morphd_bad.model", bytes);
  try {
    Policy::LoadFile(path);
    ADD_FAILURE() << "accepted; expected: " << message;
  } catch (const ModelFileError& e) {
    EXPECT_THAT(e.what(), HasSubstr(message));
    EXPECT_THAT(e.what(), HasSubstr(path));  // names the file
  }
  std::filesystem::remove(path);
}

TEST_F(ModelFileTest, RoundTripIsBitExact) {
  const proto::ModelFile f = Trained();
  const std::string path = morphd::testing::TempPath("morphd_rt.model");
  SaveModelFile(path, f);
  const std::string bytes = ReadWholeFile(path);
  const proto::ModelFile g = LoadModelFile(path);
  EXPECT_EQ(EncodeModelFile(g), bytes);
  for (int i = 0; i < f.tensors_size(); ++i)
    for (int j = 0; j < f.tensors(i).data_size(); ++j)
      ASSERT_EQ(std::memcmp(f.tensors(i).data().data() + j, g.tensors(i).data().data() + j, 4), 0);
  // Same samples from the in-memory and the loaded policy.
  auto p = Policy::FromModelFile(f);
  auto q = Policy::LoadFile(path);
  EXPECT_EQ(p->identity(), q->identity());
  EXPECT_EQ(q->meta().provenance().train_steps(), 3);
  EXPECT_EQ(q->meta().provenance().source_revision(), f.provenance().source_revision());
  Workspace wp(*p, 1), wq(*q, 1);
  std::array<float, 12> a{}, b{};
  SampleOptions o;
  o.seed = 4;
  const auto in = testing::RandomInput(2);
  ASSERT_TRUE(Sample(*p, wp, in, o, a));
  ASSERT_TRUE(Sample(*q, wq, in, o, b));
  EXPECT_EQ(a, b);
  std::filesystem::remove(path);
}

TEST_F(ModelFileTest, RefusesDamagedFiles) {
  const std::string good = EncodeModelFile(Trained());
  ExpectRefused(good.substr(0, 10), "too short for the 28-byte header");
  ExpectRefused(good.substr(0, good.size() - 100), "truncated: header says");
  ExpectRefused(good + "xx", "2 unexpected bytes after the payload");
  std::string flipped = good;
  flipped[flipped.size() / 2] ^= 0x20;
  ExpectRefused(flipped, "corrupt: payload digest");
  std::string magic = good;
  magic[0] = 'X';
  ExpectRefused(magic, "bad magic (not a morphd model file)");
  std::string version = good;
  version[8] = 9;
  ExpectRefused(version, "format version 9 is not supported");
  try {
    Policy::LoadFile("/nonexistent/morphd.model");
    FAIL();
  } catch (const ModelFileError& e) {
    EXPECT_THAT(e.what(), HasSubstr("cannot open"));
  }
}

TEST_F(ModelFileTest, RefusesMismatchedContent) {
  const proto::ModelFile good = Trained();
  {
    proto::ModelFile f = good;
    f.mutable_tensors(3)->set_shape(0, 7);
    ExpectRefused(EncodeModelFile(f), "tensor 'gru.b_hh' has shape [7], architecture needs [24]");
  }
  {
    proto::ModelFile f = good;
    f.mutable_tensors()->RemoveLast();
    ExpectRefused(EncodeModelFile(f), "tensors, architecture needs");
  }
  {
    proto::ModelFile f = good;
    f.mutable_architecture()->set_mlp_width(64);  // weights are for 32
    ExpectRefused(EncodeModelFile(f), "architecture needs [64");
  }
  {
    proto::ModelFile f = good;
    f.mutable_architecture()->set_layout_version(99);
    ExpectRefused(EncodeModelFile(f), "layout_version 99 does not match");
  }
  {
    // A file written before layout 2 carries no layout_version (1 was the default then).
    proto::ModelFile f = good;
    ASSERT_TRUE(f.architecture().has_layout_version());  // the trainer writes it
    f.mutable_architecture()->clear_layout_version();
    ExpectRefused(EncodeModelFile(f), "from before observation layout 2");
  }
  {
    proto::ModelFile f = good;
    f.mutable_normalization()->mutable_input_std()->RemoveLast();
    const int n = f.normalization().input_mean_size();  // 231 in layout 2, 243 in layout 3
    ExpectRefused(EncodeModelFile(f), "normalization.input has " + std::to_string(n) + " means and " +
                                          std::to_string(n - 1) + " stds");
  }
  {
    proto::ModelFile f = good;
    f.mutable_normalization()->set_action_std(2, 0.f);
    ExpectRefused(EncodeModelFile(f), "normalization.action[2] is not finite or has std <= 0");
  }
  {
    proto::ModelFile f = good;
    f.mutable_tensors(0)->set_data(5, std::nanf(""));
    ExpectRefused(EncodeModelFile(f), "tensor 'gru.w_ih' holds a non-finite value");
  }
  {
    proto::ModelFile f = good;
    f.mutable_schedule()->set_steps(0);
    ExpectRefused(EncodeModelFile(f), "schedule.steps must be in 1..10000");
  }
  // Writing an invalid model is refused too.
  proto::ModelFile f = good;
  f.mutable_tensors(0)->clear_data();
  EXPECT_THROW(SaveModelFile(morphd::testing::TempPath("x.model"), f), ModelFileError);
}

}  // namespace
}  // namespace morphd::models
