morphd_test(models_test
  SOURCES schedule_test.cc sampler_test.cc policy_test.cc model_file_test.cc network_test.cc
          trainer_test.cc
  DEPS morphd::models morphd::trainer GTest::gtest_main)
# Replaces global operator new to count allocations: its own binary.
morphd_test(models_alloc_test
  SOURCES policy_alloc_test.cc
  DEPS morphd::models GTest::gtest_main)
morphd_test(models_cli_test
  SOURCES cli_test.cc
  DEPS morphd::models_cli GTest::gtest_main)
