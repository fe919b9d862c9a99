add_executable(ik-bench ik_bench.cc)
cranepick_target(ik-bench)
target_link_libraries(ik-bench PRIVATE cranepick_kinematics cranepick_kdl CLI11::CLI11)

add_executable(plc-bench plc_bench.cc)
cranepick_target(plc-bench)
target_link_libraries(plc-bench PRIVATE cranepick_sim_crane_plc cranepick_process cranepick_build_paths
                      PkgConfig::MODBUS CLI11::CLI11)

# The simulated depth camera against exact depth (docs/sim.md, "Stereo depth").
add_executable(depth-bench depth_bench.cc)
cranepick_target(depth-bench)
target_link_libraries(depth-bench PRIVATE cranepick_sim_datasets CLI11::CLI11)

# Our convolution against OpenCV DNN's, layer by layer and graph by graph.
add_executable(conv-bench conv_bench.cc)
cranepick_target(conv-bench)
target_link_libraries(conv-bench PRIVATE cranepick_detection cranepick_build_paths opencv_dnn CLI11::CLI11)

# graspd end to end over loopback DDS against the PyTorch forward (bench/torch_forward.py).
if(TARGET cranepick_graspd)
  add_executable(detect-bench detect_bench.cc)
  cranepick_target(detect-bench)
  target_link_libraries(detect-bench PRIVATE cranepick_graspd cranepick_process cranepick_build_paths
                        CLI11::CLI11)
  add_dependencies(detect-bench graspd crane-sim)

  # The detector and the sequencer's choice graded by the world's grasp rules, in one process
  # (no DDS traffic, no PLC, no crane motion).
  add_executable(grade-bench grade_bench.cc)
  cranepick_target(grade-bench)
  target_link_libraries(grade-bench PRIVATE
    cranepick_graspd cranepick_sequencer_dds cranepick_sim_cell_dds cranepick_sim_datasets cranepick_sim_experiment cranepick_detection
    CLI11::CLI11)
endif()

# Concurrent detect clients, valid and malformed, against one graspd (docs/reliability.md).
if(TARGET cranepick_graspd)
  add_executable(load-bench load_bench.cc)
  cranepick_target(load-bench)
  target_link_libraries(load-bench PRIVATE cranepick_graspd cranepick_process cranepick_build_paths
                        CLI11::CLI11)
  add_dependencies(load-bench graspd crane-sim)
endif()
