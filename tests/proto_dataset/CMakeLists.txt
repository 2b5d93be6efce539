# Tests of proto/dataset_file.{h,cc} (kept apart from tests/proto/ so the two folders do not
# share a CMakeLists).
morphd_test(dataset_file_test
  SOURCES dataset_file_test.cc
  DEPS morphd::dataset GTest::gtest_main)
