#include "tests/support/log_checked_test.h"

#include "proto/logging.h"

namespace morphd::testing {

void LogCheckedTest::SetUp() {
  sink_ = std::make_shared<CaptureSink>();
  log::AddSink(sink_);
}

void LogCheckedTest::TearDown() {
  log::RemoveSink(sink_);
  const auto lines = sink_->lines();
  for (const auto& e : expected_) {
    bool found = false;
    for (const auto& l : lines)
      found = found || (l.level >= e.level && l.text.find(e.substring) != std::string::npos);
    EXPECT_TRUE(found) << "expected a log line containing '" << e.substring << "'";
  }
  for (const auto& l : lines) {
    if (l.level < spdlog::level::warn) continue;
    bool declared = false;
    for (const auto& e : expected_)
      declared = declared || (l.level >= e.level && l.text.find(e.substring) != std::string::npos);
    EXPECT_TRUE(declared) << "unexpected " << spdlog::level::to_string_view(l.level).data()
                          << " log from [" << l.logger << "]: " << l.text;
  }
}

void LogCheckedTest::ExpectLog(spdlog::level::level_enum level, const std::string& substring) {
  expected_.push_back({level, substring});
}

bool LogCheckedTest::Logged(const std::string& substring) {
  for (const auto& l : sink_->lines())
    if (l.text.find(substring) != std::string::npos) return true;
  return false;
}

}  // namespace morphd::testing
