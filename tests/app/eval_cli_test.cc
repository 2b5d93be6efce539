#include "app/eval_cli.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "proto/textproto.h"
#include "tests/support/log_checked_test.h"

namespace morphd::app {
namespace {

using ::testing::HasSubstr;

class EvalCliTest : public testing::LogCheckedTest {};

TEST_F(EvalCliTest, RefusesAnUnknownControllerNamingTheKnownOnes) {
  EXPECT_THAT([] { MakeControllerFactory("oracle", ""); },
              ::testing::ThrowsMessage<ConfigError>(HasSubstr("known: expert, policy")));
}

TEST_F(EvalCliTest, TheExpertFactoryMakesAFreshControllerEachCall) {
  const auto factory = MakeControllerFactory("expert", "");
  const auto a = factory();
  const auto b = factory();
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  EXPECT_NE(a.get(), b.get());
  EXPECT_EQ(a->name(), "expert");
}

}  // namespace
}  // namespace morphd::app
