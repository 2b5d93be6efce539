morphd_test(proto_test
  SOURCES textproto_test.cc logging_test.cc observation_test.cc robot_test.cc gait_test.cc
          cli_test.cc json_test.cc wire_test.cc
  DEPS morphd::proto GTest::gtest_main)
# wire_test reads proto/README.md (its vectors and field-number table must match the code).
target_compile_definitions(proto_test PRIVATE MORPHD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Leg kinematics and the trunk-velocity estimate (proto/leg_kinematics.h).
morphd_test(leg_kinematics_test
  SOURCES leg_kinematics_test.cc
  DEPS morphd::leg_kinematics GTest::gtest_main)
