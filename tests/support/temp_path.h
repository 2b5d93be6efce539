// A scratch file name for a test: ::testing::TempDir()/morphd_<pid>_<name>. ctest runs the same
// test binary in several processes at once (every test case on its own, and models_test again
// under each forced kernel set), so a fixed name in the shared temporary folder is a race: one
// process removes or rewrites the file another is reading. The process id keeps them apart.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <string>

namespace morphd::testing {

inline std::string TempPath(const std::string& name) {
  std::string dir = ::testing::TempDir();
  if (!dir.empty() && dir.back() != '/') dir += '/';
  return dir + "morphd_" + std::to_string(::getpid()) + "_" + name;
}

}  // namespace morphd::testing
