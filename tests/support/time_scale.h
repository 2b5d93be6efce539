// Time limits in tests, scaled for slow builds: MORPHD_TEST_TIME_SCALE (a number >= 1, e.g. 5
// under a sanitizer) multiplies every limit a test passes through TimeScaled(); unset = 1.
#pragma once

#include <cstdlib>

namespace morphd::testing {

inline double TimeScale() {
  const char* v = std::getenv("MORPHD_TEST_TIME_SCALE");
  const double s = v ? std::atof(v) : 1.0;
  return s >= 1.0 ? s : 1.0;
}

inline double TimeScaled(double seconds) { return seconds * TimeScale(); }

}  // namespace morphd::testing
