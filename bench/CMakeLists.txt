add_executable(ik-bench ik_bench.cc)
cranepick_target(ik-bench)
target_link_libraries(ik-bench PRIVATE cranepick_kinematics cranepick_kdl CLI11::CLI11)

add_executable(plc-bench plc_bench.cc)
cranepick_target(plc-bench)
target_link_libraries(plc-bench PRIVATE cranepick_plc_emulator PkgConfig::MODBUS CLI11::CLI11)
