add_executable(ik-bench ik_bench.cc)
cranepick_target(ik-bench)
target_link_libraries(ik-bench PRIVATE cranepick_kinematics cranepick_kdl CLI11::CLI11)
