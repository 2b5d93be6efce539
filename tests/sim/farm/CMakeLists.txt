morphd_test(farm_test
  SOURCES farm_test.cc
  DEPS morphd::farm GTest::gtest_main)
# The verb names a bad flag value instead of running.
add_test(NAME farm.verb_names_a_bad_clock COMMAND morphd farm --clock=fast)
set_tests_properties(farm.verb_names_a_bad_clock PROPERTIES
  PASS_REGULAR_EXPRESSION "clock must be realtime or lockstep")
add_test(NAME farm.verb_names_a_bad_robot_list COMMAND morphd farm --robots=go1=two)
set_tests_properties(farm.verb_names_a_bad_robot_list PROPERTIES
  PASS_REGULAR_EXPRESSION "robots: 'go1=two' is not name=count")
add_test(NAME farm.example_config_is_valid
  COMMAND morphd farm --check --config ${PROJECT_SOURCE_DIR}/sim/farm/configs/mixed.txtpb)
set_tests_properties(farm.example_config_is_valid PROPERTIES PASS_REGULAR_EXPRESSION "config ok")
add_test(NAME farm.verb_names_an_unknown_flag COMMAND morphd farm --faults.los=0.2)
set_tests_properties(farm.verb_names_an_unknown_flag PROPERTIES
  PASS_REGULAR_EXPRESSION "faults.los")
