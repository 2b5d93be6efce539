#include "proto/cli.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>

#include "proto/cli.pb.h"
#include "proto/server.pb.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/temp_path.h"

namespace morphd::cli {
namespace {

using CliTest = testing::LogCheckedTest;

const VerbUsage kUsage{"bench policy", "[flags]", "  test\n"};

TEST_F(CliTest, VerbFlagsTakeEitherSpellingAndBothValueForms) {
  proto::BenchPolicyFlags f;
  EXPECT_EQ(ParseVerbArgs(kUsage, {"--max-batch", "32", "--json=x.json", "--quick"}, nullptr, &f),
            std::nullopt);
  EXPECT_EQ(f.max_batch(), 32);
  EXPECT_EQ(f.json(), "x.json");
  EXPECT_TRUE(f.quick());
  proto::BenchPolicyFlags g;
  EXPECT_EQ(ParseVerbArgs(kUsage, {"--max_batch=16"}, nullptr, &g), std::nullopt);
  EXPECT_EQ(g.max_batch(), 16);
}

TEST_F(CliTest, BadArgumentsAreUsageErrors) {
  proto::BenchPolicyFlags f;
  EXPECT_EQ(ParseVerbArgs(kUsage, {"--max_btch", "3"}, nullptr, &f), 2);
  EXPECT_EQ(ParseVerbArgs(kUsage, {"--max_batch", "many"}, nullptr, &f), 2);
  EXPECT_EQ(ParseVerbArgs(kUsage, {"stray"}, nullptr, &f), 2);
  EXPECT_EQ(ParseVerbArgs(kUsage, {"--json"}, nullptr, &f), 2);         // needs a value
  EXPECT_EQ(ParseVerbArgs(kUsage, {"--config", "a.txtpb"}, nullptr, &f), 2);  // no config file
  EXPECT_EQ(ParseVerbArgs(kUsage, {"--help"}, nullptr, &f), 0);
}

TEST_F(CliTest, ConfigFileFirstThenFlagsOverItAndLocalFlagsBeforeConfigFields) {
  const std::string path = morphd::testing::TempPath("cli_test_serve.txtpb");
  std::ofstream(path) << "tcp_port: 7900\nscheduler { max_batch: 8 }\n";
  proto::ServeConfig config;
  proto::ServeFlags flags;
  EXPECT_EQ(ParseVerbArgs({"serve", "", ""},
                          {"--scheduler.max-batch", "12", "--config", path, "--check"}, &config,
                          &flags),
            std::nullopt);
  EXPECT_EQ(config.tcp_port(), 7900);                 // from the file
  EXPECT_EQ(config.scheduler().max_batch(), 12);      // the flag wins, wherever it stands
  EXPECT_TRUE(flags.check());                         // the verb's own flag
  std::remove(path.c_str());
}

}  // namespace
}  // namespace morphd::cli
