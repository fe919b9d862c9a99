# The sequencer against the real PLC emulator over loopback TCP (only the detector is scripted),
# and crane-sequencer as a process against graspd over loopback DDS.
# Built like cranepick_gtest, but its CTest names carry the prefix "sequencer." so that
# `ctest -R ^sequencer` selects them, and each gets a timeout that fits whole pick cycles.
add_executable(sequencer_test
  crane_sequencer_process_test.cc
  path_planner_test.cc
  sequencer_test.cc)
cranepick_target(sequencer_test)
target_link_libraries(sequencer_test PRIVATE cranepick_sequencer_dds cranepick_sim_crane_plc
                      cranepick_build_paths GTest::gtest GTest::gmock GTest::gtest_main)
add_dependencies(sequencer_test crane-sequencer graspd crane-sim)
gtest_discover_tests(sequencer_test TEST_PREFIX "sequencer." DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT "${CRANEPICK_TEST_ENV}" TIMEOUT 300)
