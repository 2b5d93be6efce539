#include "proto/json.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include <google/protobuf/util/json_util.h>

#include "proto/results.pb.h"
#include "tests/support/log_checked_test.h"

namespace morphd::json {
namespace {

using JsonTest = testing::LogCheckedTest;

TEST_F(JsonTest, EveryFieldIsPrintedAndStringsAreEscaped) {
  proto::LoadgenPoint p;
  p.set_robots(3);
  p.set_sent(12345678901.0);  // a 64-bit count: printed as a number, not a string
  const std::string empty_error = Print(p);
  EXPECT_NE(empty_error.find("\"robots\":3"), std::string::npos);
  EXPECT_NE(empty_error.find("\"sent\":12345678901"), std::string::npos);
  EXPECT_NE(empty_error.find("\"p99_ms\":0"), std::string::npos);  // at its default, still there
  EXPECT_EQ(empty_error.find("\"error\""), std::string::npos);    // optional: only when set
  p.set_error("robot 0: \"refused\"\n");
  const std::string s = Print(p);
  EXPECT_NE(s.find("\"error\":\"robot 0: \\\"refused\\\"\\n\""), std::string::npos) << s;
  proto::LoadgenPoint back;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(s, &back).ok());
  EXPECT_EQ(back.error(), p.error());
}

TEST_F(JsonTest, NullableNumbersAndRounding) {
  proto::LatencySummary l;
  *l.mutable_p50_ms() = NumberOrNull(2.5);
  *l.mutable_p99_ms() = NumberOrNull(std::numeric_limits<double>::infinity());
  *l.mutable_max_ms() = NumberOrNull(5e9, /*null_from=*/1e9);
  *l.mutable_p90_ms() = Null();
  *l.mutable_p99_9_ms() = NumberOrNull(std::nan(""));
  *l.mutable_max_measured_ms() = Bool(true);
  const std::string s = Print(l);
  EXPECT_NE(s.find("\"p50_ms\":2.5"), std::string::npos) << s;
  EXPECT_NE(s.find("\"p99_ms\":null"), std::string::npos) << s;
  EXPECT_NE(s.find("\"max_ms\":null"), std::string::npos) << s;
  EXPECT_NE(s.find("\"p90_ms\":null"), std::string::npos) << s;
  EXPECT_NE(s.find("\"p99_9_ms\":null"), std::string::npos) << s;
  EXPECT_NE(s.find("\"max_measured_ms\":true"), std::string::npos) << s;
  EXPECT_EQ(Significant(0.123456789, 5), 0.12346);
  EXPECT_EQ(Significant(123456.0, 3), 123000.0);
  EXPECT_EQ(Fixed(2.0004, 3), 2.0);
  EXPECT_EQ(Fixed(0.00001234, 5), 0.00001);
  EXPECT_TRUE(std::isinf(Significant(std::numeric_limits<double>::infinity(), 5)));
}

TEST_F(JsonTest, MembersAfterTheHeadsFieldsWithPlainNamesOnly) {
  proto::ServerBench head;
  head.set_bench("server");
  proto::ServerBenchSampler a;
  a.set_max_batch(64);
  const std::string s = PrintWithMembers(head, {{"ddpm60", &a}, {"ddim10", &a}});
  EXPECT_EQ(s.front(), '{');
  EXPECT_EQ(s.back(), '}');
  EXPECT_NE(s.find("\"bench\":\"server\""), std::string::npos);
  EXPECT_NE(s.find(",\"ddpm60\":{"), std::string::npos) << s;
  EXPECT_NE(s.find(",\"ddim10\":{"), std::string::npos) << s;
  EXPECT_NE(s.find("\"max_batch\":64"), std::string::npos);
  EXPECT_THROW(PrintWithMembers(head, {{"bad\"key", &a}}), std::invalid_argument);
  EXPECT_THROW(PrintWithMembers(head, {{"", &a}}), std::invalid_argument);
}

}  // namespace
}  // namespace morphd::json
