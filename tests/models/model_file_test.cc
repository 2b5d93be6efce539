#include "models/model_file.h"

#include <gtest/gtest.h>

#include "tests/support/log_checked_test.h"

namespace morphd::models {
namespace {
using ModelFileTest = morphd::testing::LogCheckedTest;
TEST_F(ModelFileTest, Placeholder) { SUCCEED(); }
}  // namespace
}  // namespace morphd::models
