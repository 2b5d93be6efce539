#include "sim/experts/collector.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "proto/dataset_file.h"
#include "proto/gait.h"
#include "proto/textproto.h"
#include "tests/support/log_checked_test.h"

namespace morphd::experts {
namespace {

class CollectorTest : public testing::LogCheckedTest {
 protected:
  void SetUp() override {
    LogCheckedTest::SetUp();
    path_ = (std::filesystem::temp_directory_path() /
             ("morphd_collect_test_" + std::to_string(::getpid()) + ".mdds")).string();
    std::filesystem::remove(path_);
  }
  void TearDown() override {
    std::filesystem::remove(path_);
    LogCheckedTest::TearDown();
  }
  proto::CollectConfig Tiny(int samples) {
    proto::CollectConfig c;
    c.set_out(path_);
    c.set_samples(samples);
    c.set_robots("go1");
    c.set_gaits("trot,pace");
    c.set_workers(2);
    c.set_episode_s(1.0);
    c.set_progress(false);
    c.set_chunk_samples(64);
    return c;
  }
  // Collect(c) refuses `c` with a ConfigError whose message names `what`.
  static void ExpectRefused(const proto::CollectConfig& c, const std::string& what) {
    try {
      Collect(c);
      ADD_FAILURE() << "collect accepted the config; expected a ConfigError naming " << what;
    } catch (const ConfigError& e) {
      EXPECT_THAT(e.what(), ::testing::HasSubstr(what));
    }
  }
  std::string path_;
};

TEST_F(CollectorTest, WritesEvenSamplesPerGaitWithTagsAndResumes) {
  CollectStats s = Collect(Tiny(120));
  EXPECT_EQ(s.samples, 120u);
  {
    dataset::Reader r(path_);
    const dataset::FileSummary sum = r.Validate();
    EXPECT_EQ(sum.n_samples, 120u);
    EXPECT_EQ((sum.counts.at({"go1", static_cast<uint32_t>(Gait::kTrot)})), 60u);
    EXPECT_EQ((sum.counts.at({"go1", static_cast<uint32_t>(Gait::kPace)})), 60u);
    for (const auto& x : r.ReadAll()) {
      EXPECT_EQ(x.robot, "go1");
      EXPECT_EQ(x.robot_index, 0u);
      EXPECT_EQ(x.input.gait, GaitTheta(static_cast<Gait>(x.gait)));
      EXPECT_FLOAT_EQ(x.input.profile[5], 4.8f);  // Go1 base mass, Table I
      // One single-axis command per episode.
      int axes = 0;
      for (float v : x.input.command) axes += v != 0.f;
      EXPECT_LE(axes, 1);
      EXPECT_GE(x.slope_deg, -16.f);  // a share of the sloped episodes walks down
      EXPECT_LE(x.slope_deg, 16.f);
      EXPECT_LT(x.step, 50u);
      // The history's newest step holds the last action (the same episode's previous sample).
      if (x.step == 0) {
        for (int k = 0; k < obs::kActionDim; ++k)
          EXPECT_EQ(x.input.history[3 * obs::kStepDim + obs::kLastAction + k], 0.f);
      }
    }
  }
  // Resume: a larger target appends only what is missing.
  s = Collect(Tiny(160));
  EXPECT_EQ(s.existing, 120u);
  EXPECT_EQ(s.samples, 40u);
  dataset::Reader r(path_);
  const dataset::FileSummary sum = r.Validate();
  EXPECT_EQ((sum.counts.at({"go1", static_cast<uint32_t>(Gait::kTrot)})), 80u);
  EXPECT_EQ((sum.counts.at({"go1", static_cast<uint32_t>(Gait::kPace)})), 80u);
}

TEST_F(CollectorTest, ConsecutiveSamplesShareTheHistory) {
  proto::CollectConfig c = Tiny(50);
  c.set_gaits("trot");
  c.set_workers(1);
  Collect(c);
  const auto all = dataset::Reader(path_).ReadAll();
  ASSERT_EQ(all.size(), 50u);
  for (size_t i = 1; i < all.size(); ++i) {
    if (all[i].step != all[i - 1].step + 1) continue;
    // Step t's history[0..2] is step t-1's history[1..3]; its last action is t-1's action.
    for (int k = 0; k < 3 * obs::kStepDim; ++k)
      ASSERT_EQ(all[i].input.history[k], all[i - 1].input.history[k + obs::kStepDim]);
    for (int k = 0; k < obs::kActionDim; ++k)
      ASSERT_EQ(all[i].input.history[3 * obs::kStepDim + obs::kLastAction + k], all[i - 1].action[k]);
  }
}

// The shipped expert bounds uphill at other PD gains than Go1's description: the collector says so,
// and with description_gains it keeps the description's gains and says nothing.
// The shipped expert converts the soft cells' targets (gain_equivalent_targets), so a collection
// warns of targets meant for other gains only when an expert config turns that off, and
// --description_gains leaves none either.
TEST_F(CollectorTest, WarnsOfCellsAtScaledGainsOnlyWithoutEquivalentTargets) {
  proto::CollectConfig c = Tiny(20);
  c.set_gaits("bound");
  const std::string soft = path_ + ".expert.txtpb";
  std::ofstream(soft) << "gain_equivalent_targets: false\n";
  proto::CollectConfig scaled = c;
  scaled.set_expert_config(soft);
  ExpectLog(spdlog::level::warn, "scales the PD gains in go1 bound slope (kp x0.63):");
  Collect(scaled);
  for (int fix = 0; fix < 2; ++fix) {
    std::filesystem::remove(path_);
    const size_t before = Lines().size();
    proto::CollectConfig f = fix == 0 ? c : scaled;
    if (fix == 1) f.set_description_gains(true);
    Collect(f);
    const auto lines = Lines();
    for (size_t i = before; i < lines.size(); ++i)
      EXPECT_EQ(lines[i].text.find("scales the PD gains"), std::string::npos) << lines[i].text;
  }
  std::filesystem::remove(soft);
}

TEST_F(CollectorTest, DownhillFractionFlipsTheSlopeOfSlopedEpisodes) {
  proto::CollectConfig c = Tiny(60);
  c.set_gaits("trot");
  c.set_flat_fraction(0);
  c.set_downhill_fraction(1);
  Collect(c);
  for (const auto& x : dataset::Reader(path_).ReadAll()) {
    EXPECT_LT(x.slope_deg, 0.f);
    EXPECT_GE(x.slope_deg, -16.f);
  }
  std::filesystem::remove(path_);
  c.set_downhill_fraction(0);
  Collect(c);
  for (const auto& x : dataset::Reader(path_).ReadAll()) EXPECT_GT(x.slope_deg, 0.f);
  c.set_downhill_fraction(1.5);
  ExpectRefused(c, "--downhill_fraction");
}

// --min_slope raises the lower end of the sloped episodes' range, up and down alike.
TEST_F(CollectorTest, MinSlopeKeepsSlopedEpisodesInsideTheRange) {
  proto::CollectConfig c = Tiny(60);
  c.set_gaits("trot");
  c.set_flat_fraction(0);
  c.set_min_slope(12);
  c.set_downhill_fraction(0.5);
  Collect(c);
  bool up = false, down = false;
  for (const auto& x : dataset::Reader(path_).ReadAll()) {
    EXPECT_GE(std::abs(x.slope_deg), 12.f);
    EXPECT_LE(std::abs(x.slope_deg), 16.f);
    (x.slope_deg > 0 ? up : down) = true;
  }
  EXPECT_TRUE(up || down);
  std::filesystem::remove(path_);
  c.set_min_slope(17);
  ExpectRefused(c, "--min_slope");
  c.set_min_slope(-1);
  EXPECT_THROW(Collect(c), ConfigError);
}

// --axes limits the commanded axis: "wz" alone collects turning episodes only.
TEST_F(CollectorTest, AxesLimitTheCommandedAxis) {
  proto::CollectConfig c = Tiny(100);
  c.set_axes("wz");
  Collect(c);
  const auto samples = dataset::Reader(path_).ReadAll();
  ASSERT_EQ(samples.size(), 100u);
  for (const auto& x : samples) {
    EXPECT_EQ(x.input.command[0], 0.f);
    EXPECT_EQ(x.input.command[1], 0.f);
    EXPECT_NE(x.input.command[2], 0.f);
    EXPECT_LE(std::abs(x.input.command[2]), 0.6f);
  }
  std::filesystem::remove(path_);
  for (const char* bad : {"wz,yaw", "vx,vx", ""}) {
    c.set_axes(bad);
    SCOPED_TRACE(bad);
    ExpectRefused(c, "--axes");
  }
}

TEST_F(CollectorTest, RefusesUnknownRobotsAndGaits) {
  proto::CollectConfig c = Tiny(10);
  c.set_robots("go1,spot");
  ExpectRefused(c, "unknown robot 'spot'");
  c.set_robots("go1");
  c.set_gaits("trot,gallop");
  EXPECT_THROW(Collect(c), ConfigError);
}

}  // namespace
}  // namespace morphd::experts
