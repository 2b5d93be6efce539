morphd_test(models_test
  SOURCES schedule_test.cc sampler_test.cc policy_test.cc model_file_test.cc network_test.cc
          trainer_test.cc kernels_test.cc
  DEPS morphd::models morphd::trainer GTest::gtest_main)
# The shipped model (models/policies/default.model) for the half-weight test.
target_compile_definitions(models_test PRIVATE MORPHD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The policy, trainer and kernel tests again with each narrower kernel set forced
# (MORPHD_KERNEL, models/kernels.h); skipped where this CPU cannot run that set.
foreach(kernel avx2 generic)
  add_test(NAME models_test_kernel_${kernel}
           COMMAND models_test --gtest_filter=Policy*:Trainer*:Kernels*:Network*)
  set_tests_properties(models_test_kernel_${kernel} PROPERTIES
    ENVIRONMENT MORPHD_KERNEL=${kernel} LABELS unit
    SKIP_REGULAR_EXPRESSION "not a kernel set this CPU runs")
endforeach()
# Replaces global operator new to count allocations: its own binary.
morphd_test(models_alloc_test
  SOURCES policy_alloc_test.cc
  DEPS morphd::models GTest::gtest_main)
morphd_test(models_cli_test
  SOURCES cli_test.cc
  DEPS morphd::models_cli GTest::gtest_main)
# A kernel set this CPU cannot run (or no such set) is refused by name, not a crash.
add_test(NAME models_kernel_env_refused COMMAND $<TARGET_FILE:morphd> version)
set_tests_properties(models_kernel_env_refused PROPERTIES
  ENVIRONMENT MORPHD_KERNEL=sse9 LABELS unit
  PASS_REGULAR_EXPRESSION "MORPHD_KERNEL=sse9: not a kernel set this CPU runs \\(compiled: [a-z0-9 ]+; this CPU runs: [a-z0-9 ]*generic\\)")
# MORPHD_HIDDEN_WEIGHTS (models/policy.h HiddenWeights): a value that is not fp32 or fp16 is
# refused by name.
add_test(NAME models_hidden_weights_env_refused COMMAND $<TARGET_FILE:morphd> bench policy --profile_b1 1)
set_tests_properties(models_hidden_weights_env_refused PROPERTIES
  ENVIRONMENT MORPHD_HIDDEN_WEIGHTS=fp8 LABELS unit
  PASS_REGULAR_EXPRESSION "MORPHD_HIDDEN_WEIGHTS=fp8: not fp32 or fp16")
