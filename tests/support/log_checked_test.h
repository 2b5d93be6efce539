// Base fixture for every morphd test: captures all log lines, and fails the test on any warning
// or error it did not declare with ExpectLog(). (After MuJoCo's MujocoTest and spdlog's
// tests/test_sink.h.)
#pragma once

#include <gtest/gtest.h>
#include <spdlog/sinks/base_sink.h>

#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace morphd::testing {

struct CapturedLine {
  spdlog::level::level_enum level;
  std::string logger;
  std::string text;
};

class CaptureSink : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::vector<CapturedLine> lines() {
    std::lock_guard<std::mutex> lock(mutex_);
    return lines_;
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    lines_.push_back({msg.level, std::string(msg.logger_name.begin(), msg.logger_name.end()),
                      std::string(msg.payload.begin(), msg.payload.end())});
  }
  void flush_() override {}

 private:
  std::vector<CapturedLine> lines_;
};

class LogCheckedTest : public ::testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;

  // Declares that a line at `level` or above containing `substring` is expected; the test
  // fails if no such line appears.
  void ExpectLog(spdlog::level::level_enum level, const std::string& substring);
  // Every line captured so far.
  std::vector<CapturedLine> Lines() { return sink_->lines(); }
  bool Logged(const std::string& substring);

 private:
  struct Expectation {
    spdlog::level::level_enum level;
    std::string substring;
  };
  std::shared_ptr<CaptureSink> sink_;
  std::vector<Expectation> expected_;
};

}  // namespace morphd::testing
