# The sequencer against the real PLC emulator over loopback TCP (only the detector is scripted).
# Built like cranepick_gtest, but its CTest names carry the prefix "sequencer." so that
# `ctest -R ^sequencer` selects them, and each gets a timeout that fits a whole pick cycle.
add_executable(sequencer_test sequencer_test.cc path_planner_test.cc)
cranepick_target(sequencer_test)
target_link_libraries(sequencer_test PRIVATE cranepick_sequencer cranepick_plc_emulator
                      GTest::gtest GTest::gmock GTest::gtest_main)
target_compile_definitions(sequencer_test PRIVATE
  CRANEPICK_SOURCE_DIR="${CMAKE_SOURCE_DIR}" CRANEPICK_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
gtest_discover_tests(sequencer_test TEST_PREFIX "sequencer." DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT "${CRANEPICK_TEST_ENV}" TIMEOUT 240)
