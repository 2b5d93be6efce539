#include "proto/logging.h"

#include <gmock/gmock.h>
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include "proto/textproto.h"
#include "tests/support/log_checked_test.h"

namespace morphd {
namespace {

using LoggingTest = testing::LogCheckedTest;

TEST_F(LoggingTest, ComponentLoggersShareTheCaptureSink) {
  log::Get("unit")->info("{} hello {}", log::SessionTag(42), 7);
  bool found = false;
  for (const auto& l : Lines())
    found = found || (l.logger == "unit" && l.text == "s=0000002a hello 7");
  EXPECT_TRUE(found);
}

TEST_F(LoggingTest, DeclaredWarningsPass) {
  ExpectLog(spdlog::level::warn, "declared trouble");
  log::Get("unit")->warn("declared trouble here");
}

TEST_F(LoggingTest, LevelFiltersLines) {
  proto::LogConfig c;
  c.set_level("warn");
  log::Setup(c);
  log::Get("unit")->info("filtered out");
  EXPECT_FALSE(Logged("filtered out"));
  c.set_level("info");
  log::Setup(c);
  log::Get("unit")->info("let through");
  EXPECT_TRUE(Logged("let through"));
}

TEST_F(LoggingTest, BadLevelIsRefused) {
  proto::LogConfig c;
  c.set_level("loud");
  EXPECT_THROW(log::Setup(c), ConfigError);
}

// The fixture itself must catch an undeclared warning: run a nested check by hand.
TEST(LogCheckedFixture, UndeclaredWarningFailsTheTest) {
  class Probe : public testing::LogCheckedTest {
   public:
    void TestBody() override { log::Get("unit")->warn("surprise"); }
    void SetUpForTest() { SetUp(); }
    void TearDownForTest() { TearDown(); }
  };
  ::testing::TestPartResultArray failures;
  {
    ::testing::ScopedFakeTestPartResultReporter reporter(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &failures);
    Probe p;
    p.SetUpForTest();
    p.TestBody();
    p.TearDownForTest();
  }
  ASSERT_EQ(failures.size(), 1);
  EXPECT_THAT(failures.GetTestPartResult(0).message(), ::testing::HasSubstr("surprise"));
}

}  // namespace
}  // namespace morphd
