# The motion sequencer: state machine, task-space paths, PLC streaming (no DDS in here).
add_library(cranepick_sequencer
  config.cc
  motion_executor.cc
  path_planner.cc
  report.cc
  sequencer.cc)
cranepick_target(cranepick_sequencer)
target_include_directories(cranepick_sequencer PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_sequencer
  PUBLIC cranepick_kinematics cranepick_plc cranepick_common cranepick_dds nlohmann_json::nlohmann_json)

# Its DDS side: graspd as the detection source, crane/state and crane/pick_events.
add_library(cranepick_sequencer_dds dds_links.cc)
cranepick_target(cranepick_sequencer_dds)
target_link_libraries(cranepick_sequencer_dds PUBLIC cranepick_sequencer cranepick_messaging)

add_executable(crane-sequencer crane_sequencer_main.cc)
cranepick_target(crane-sequencer)
target_link_libraries(crane-sequencer PRIVATE cranepick_sequencer_dds CLI11::CLI11 PkgConfig::SYSTEMD
                      Threads::Threads)

# plc-cli: a hand tool that moves the crane through the PLC link within the crane model's limits.
add_executable(plc-cli plc_cli_main.cc)
cranepick_target(plc-cli)
target_link_libraries(plc-cli PRIVATE cranepick_plc cranepick_kinematics CLI11::CLI11)
