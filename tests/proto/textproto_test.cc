#include "proto/textproto.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "proto/config.pb.h"
#include "proto/robot.pb.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/temp_path.h"

namespace morphd {
namespace {

using ::testing::HasSubstr;
using TextProtoTest = testing::LogCheckedTest;

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "<no error>";
}

TEST_F(TextProtoTest, DefaultsComeFromTheProto) {
  proto::LogConfig c;
  EXPECT_EQ(c.level(), "info");
  EXPECT_FALSE(c.has_level());
}

TEST_F(TextProtoTest, ParsesAndNamesLineAndFieldOfErrors) {
  proto::RobotDescription d;
  ParseTextProto("name: \"go1\"\nprofile { base_mass: 4.8 }\n", "go1.txtpb", &d);
  EXPECT_EQ(d.name(), "go1");
  EXPECT_DOUBLE_EQ(d.profile().base_mass(), 4.8);

  const std::string err = ErrorOf([] {
    proto::RobotDescription d2;
    ParseTextProto("name: \"go1\"\nprofile {\n  base_mas: 4.8\n}\n", "go1.txtpb", &d2);
  });
  EXPECT_THAT(err, HasSubstr("go1.txtpb:3:"));
  EXPECT_THAT(err, HasSubstr("base_mas"));
}

TEST_F(TextProtoTest, RejectsWrongType) {
  const std::string err = ErrorOf([] {
    proto::RobotDescription d;
    ParseTextProto("foot_radius: \"big\"", "x.txtpb", &d);
  });
  EXPECT_THAT(err, HasSubstr("x.txtpb:1:"));
}

TEST_F(TextProtoTest, MissingFileIsNamed) {
  const std::string err = ErrorOf([] {
    proto::LogConfig c;
    LoadTextProtoFile("/nonexistent/dir/log.txtpb", &c);
  });
  EXPECT_THAT(err, HasSubstr("cannot open config file '/nonexistent/dir/log.txtpb'"));
}

TEST_F(TextProtoTest, LoadsFileThenFlagsOverride) {
  const std::string path = morphd::testing::TempPath("robot_flags.txtpb");
  {
    std::ofstream(path) << "name: \"stoch5\"\nprofile { base_mass: 38.07 thigh_length: 0.35 }\n";
  }
  proto::RobotDescription d;
  LoadTextProtoFile(path, &d);
  const auto rest = ApplyFlagOverrides(
      &d, {"--profile.base_mass=40", "positional", "--name", "s5b", "--hip.kp", "900", "--x"},
      {"x"});
  EXPECT_DOUBLE_EQ(d.profile().base_mass(), 40.0);
  EXPECT_DOUBLE_EQ(d.profile().thigh_length(), 0.35);  // untouched by the flags
  EXPECT_EQ(d.name(), "s5b");
  EXPECT_DOUBLE_EQ(d.hip().kp(), 900.0);
  EXPECT_THAT(rest, ::testing::ElementsAre("positional", "--x"));
  std::remove(path.c_str());
}

TEST_F(TextProtoTest, BadFlagsAreNamed) {
  proto::RobotDescription d;
  EXPECT_THAT(ErrorOf([&] { ApplyFlagOverrides(&d, {"--profile.bass=1"}); }),
              HasSubstr("unknown flag --profile.bass"));
  EXPECT_THAT(ErrorOf([&] { ApplyFlagOverrides(&d, {"--foot_radius=abc"}); }),
              HasSubstr("bad value 'abc' for flag --foot_radius"));
  EXPECT_THAT(ErrorOf([&] { ApplyFlagOverrides(&d, {"--foot_radius"}); }),
              HasSubstr("needs a value"));
  EXPECT_THAT(ErrorOf([&] { ApplyFlagOverrides(&d, {"--profile=1"}); }),
              HasSubstr("message field"));
}

TEST_F(TextProtoTest, StringFlagValuesAreQuotedSafely) {
  proto::LogConfig c;
  SetFieldFromString(&c, "file", "a \"quoted\" \\ path");
  EXPECT_EQ(c.file(), "a \"quoted\" \\ path");
}

TEST_F(TextProtoTest, DescribeFlagsListsDefaults) {
  proto::LogConfig c;
  const std::string help = DescribeFlags(c);
  EXPECT_THAT(help, HasSubstr("--level (string, default \"info\")"));
  EXPECT_THAT(help, HasSubstr("--file"));
}

}  // namespace
}  // namespace morphd
