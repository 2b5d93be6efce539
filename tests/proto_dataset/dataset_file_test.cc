#include "proto/dataset_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "tests/support/log_checked_test.h"

namespace morphd::dataset {
namespace {

using ::testing::HasSubstr;

class DatasetFileTest : public testing::LogCheckedTest {
 protected:
  void SetUp() override {
    LogCheckedTest::SetUp();
    dir_ = std::filesystem::temp_directory_path() /
           ("morphd_dataset_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / "d.mdds").string();
  }
  void TearDown() override {
    std::filesystem::remove_all(dir_);
    LogCheckedTest::TearDown();
  }

  // A sample whose every value derives from `i`, so each can be checked after a round trip.
  static Sample Make(int i) {
    Sample s;
    for (int k = 0; k < obs::kHistoryDim; ++k) s.input.history[k] = 0.001f * i + k;
    for (int k = 0; k < obs::kProfileDim; ++k) s.input.profile[k] = 0.5f * k + i;
    s.input.command = {0.1f * i, -0.2f, 0.3f};
    s.input.gait = {0.5f, 0.f, static_cast<float>(i % 2)};
    for (int k = 0; k < obs::kActionDim; ++k) s.action[k] = -0.01f * k * i;
    s.robot_index = static_cast<uint32_t>(i % 3);
    s.robot = s.robot_index == 0 ? "go1" : s.robot_index == 1 ? "stoch4" : "stoch5";
    s.gait = static_cast<uint32_t>(i % 4);
    s.slope_deg = 0.25f * i;
    s.episode_seed = 1000000007ull * i;
    s.step = static_cast<uint32_t>(7 * i);
    return s;
  }
  static void ExpectSame(const Sample& a, const Sample& b) {
    EXPECT_EQ(a.input.history, b.input.history);
    EXPECT_EQ(a.input.profile, b.input.profile);
    EXPECT_EQ(a.input.command, b.input.command);
    EXPECT_EQ(a.input.gait, b.input.gait);
    EXPECT_EQ(a.action, b.action);
    EXPECT_EQ(a.robot, b.robot);
    EXPECT_EQ(a.robot_index, b.robot_index);
    EXPECT_EQ(a.gait, b.gait);
    EXPECT_EQ(a.slope_deg, b.slope_deg);
    EXPECT_EQ(a.episode_seed, b.episode_seed);
    EXPECT_EQ(a.step, b.step);
  }
  void FlipByte(uint64_t offset) {
    std::fstream f(path_, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(static_cast<std::streamoff>(offset));
    char c;
    f.read(&c, 1);
    c = static_cast<char>(c ^ 0x5A);
    f.seekp(static_cast<std::streamoff>(offset));
    f.write(&c, 1);
  }

  std::filesystem::path dir_;
  std::string path_;
};

TEST_F(DatasetFileTest, Crc32MatchesTheStandardCheckValue) {
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
  // Incremental equals one shot.
  EXPECT_EQ(Crc32("6789", 4, Crc32("12345", 5)), 0xCBF43926u);
}

TEST_F(DatasetFileTest, RoundTripsEveryFieldAcrossChunks) {
  {
    Writer w(path_, Writer::Mode::kCreate, "unit test", /*chunk_samples=*/4);
    for (int i = 0; i < 10; ++i) w.Add(Make(i));
    EXPECT_EQ(w.samples_written(), 8u);  // two full chunks so far
  }
  Reader r(path_);
  EXPECT_EQ(r.header().description(), "unit test");
  EXPECT_EQ(r.header().history_dim(), static_cast<uint32_t>(obs::kHistoryDim));
  std::vector<Sample> chunk;
  ASSERT_TRUE(r.NextChunk(&chunk));
  EXPECT_EQ(chunk.size(), 4u);
  const auto all = r.ReadAll();
  ASSERT_EQ(all.size(), 10u);
  for (int i = 0; i < 10; ++i) ExpectSame(all[i], Make(i));
  const FileSummary s = r.Validate();
  EXPECT_EQ(s.n_chunks, 3u);
  EXPECT_EQ(s.n_samples, 10u);
  EXPECT_EQ(s.truncated_bytes, 0u);
  EXPECT_EQ((s.counts.at({"go1", 0})), 1u);  // i = 0 only (i % 3 == 0 and i % 4 == 0 -> 0)
}

TEST_F(DatasetFileTest, AppendResumesAfterExistingChunks) {
  {
    Writer w(path_, Writer::Mode::kCreate, "", 3);
    for (int i = 0; i < 5; ++i) w.Add(Make(i));
  }
  {
    Writer w(path_, Writer::Mode::kAppend, "", 3);
    EXPECT_EQ(w.existing().n_samples, 5u);
    for (int i = 5; i < 9; ++i) w.Add(Make(i));
  }
  const auto all = Reader(path_).ReadAll();
  ASSERT_EQ(all.size(), 9u);
  for (int i = 0; i < 9; ++i) ExpectSame(all[i], Make(i));
}

TEST_F(DatasetFileTest, CreateRefusesAnExistingFileAndAppendAMissingOne) {
  { Writer w(path_, Writer::Mode::kCreate); }
  try {
    Writer w(path_, Writer::Mode::kCreate);
    FAIL() << "created over an existing file";
  } catch (const DatasetError& e) {
    EXPECT_THAT(e.what(), HasSubstr("already exists"));
  }
  try {
    Writer w(path_ + ".missing", Writer::Mode::kAppend);
    FAIL() << "appended to a missing file";
  } catch (const DatasetError& e) {
    EXPECT_THAT(e.what(), HasSubstr("does not exist"));
  }
}

TEST_F(DatasetFileTest, CrashLosesOnlyTheLastChunkAndAppendCutsItOff) {
  {
    Writer w(path_, Writer::Mode::kCreate, "", 2);
    for (int i = 0; i < 6; ++i) w.Add(Make(i));
  }
  const auto full = std::filesystem::file_size(path_);
  // Simulate a crash in the middle of writing the third chunk.
  std::filesystem::resize_file(path_, full - 100);
  ExpectLog(spdlog::level::warn, "incomplete last chunk");
  {
    Reader r(path_);
    const auto all = r.ReadAll();
    ASSERT_EQ(all.size(), 4u);
    ExpectSame(all[3], Make(3));
  }
  {
    Writer w(path_, Writer::Mode::kCreateOrAppend, "", 2);
    EXPECT_EQ(w.existing().n_samples, 4u);
    EXPECT_GT(w.existing().truncated_bytes, 0u);
    w.Add(Make(4));
    w.Add(Make(5));
  }
  Reader r(path_);
  const FileSummary s = r.Validate();
  EXPECT_EQ(s.n_samples, 6u);
  EXPECT_EQ(s.truncated_bytes, 0u);
  const auto all = r.ReadAll();
  ASSERT_EQ(all.size(), 6u);
  for (int i = 0; i < 6; ++i) ExpectSame(all[i], Make(i));
}

TEST_F(DatasetFileTest, ACorruptPayloadIsRefusedNamingTheChunk) {
  {
    Writer w(path_, Writer::Mode::kCreate, "", 2);
    for (int i = 0; i < 4; ++i) w.Add(Make(i));
  }
  FlipByte(std::filesystem::file_size(path_) - 10);  // inside chunk 1's payload
  Reader r(path_);
  try {
    r.ReadAll();
    FAIL() << "read a corrupt file";
  } catch (const DatasetError& e) {
    EXPECT_THAT(e.what(), HasSubstr("chunk 1"));
    EXPECT_THAT(e.what(), HasSubstr("checksum mismatch"));
  }
  // Append refuses it too.
  EXPECT_THROW(Writer(path_, Writer::Mode::kAppend), DatasetError);
}

TEST_F(DatasetFileTest, ACorruptHeaderOrAForeignFileIsRefused) {
  {
    std::ofstream f(path_, std::ios::binary);
    f << "this is not a dataset at all";
  }
  try {
    Reader r(path_);
    FAIL();
  } catch (const DatasetError& e) {
    EXPECT_THAT(e.what(), HasSubstr("not a morphd dataset"));
  }
  std::filesystem::remove(path_);
  { Writer w(path_, Writer::Mode::kCreate, "some description"); }
  FlipByte(14);  // inside the header message
  try {
    Reader r(path_);
    FAIL();
  } catch (const DatasetError& e) {
    EXPECT_THAT(e.what(), HasSubstr("header checksum mismatch"));
  }
}

TEST_F(DatasetFileTest, RefusesConflictingRobotIndices) {
  Writer w(path_, Writer::Mode::kCreate, "", 8);
  Sample a = Make(0), b = Make(0);
  b.robot = "other";
  w.Add(a);
  EXPECT_THROW(w.Add(b), DatasetError);
}

}  // namespace
}  // namespace morphd::dataset
