# The motion sequencer: state machine, task-space paths, PLC streaming.
add_library(cranepick_sequencer
  config.cc
  motion_executor.cc
  path_planner.cc
  sequencer.cc)
cranepick_target(cranepick_sequencer)
target_include_directories(cranepick_sequencer PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_sequencer PUBLIC cranepick_kinematics cranepick_plc cranepick_common)
