cranepick_gtest(sim_test
  SOURCES
    camera_test.cc
    dataset_writer_test.cc
    experiment_test.cc
    datasets_test.cc
    geometry_test.cc
    grasp_labels_test.cc
    log_pile_test.cc
    renderer_test.cc
  LIBS cranepick_sim_datasets cranepick_sim_experiment opencv_imgproc opencv_imgcodecs)

# crane-sim end to end: its output lines and its refusals (the figures are not judged here).
set(CRANE_SIM_ARGS --camera ${PROJECT_SOURCE_DIR}/deploy/config/camera.yaml
                   --sequencer ${PROJECT_SOURCE_DIR}/deploy/config/sequencer.yaml)
string(JOIN " " CRANE_SIM_ARGS_SH ${CRANE_SIM_ARGS})
set(CRANE_SIM_SCRATCH ${CMAKE_CURRENT_BINARY_DIR}/crane-sim-scratch)
add_test(NAME crane_sim_dataset_runs
         COMMAND ${CMAKE_COMMAND} -E env bash -c
                 "rm -rf '${CRANE_SIM_SCRATCH}/dataset' && '$<TARGET_FILE:crane-sim>' dataset --out '${CRANE_SIM_SCRATCH}/dataset' --scenes 8 --seed 3 --min-logs 2 --max-logs 6 ${CRANE_SIM_ARGS_SH} && ls '${CRANE_SIM_SCRATCH}/dataset/rgb' | wc -l")
set_tests_properties(crane_sim_dataset_runs PROPERTIES TIMEOUT 120
  PASS_REGULAR_EXPRESSION "dataset: scenes=8 logs=[0-9]+ grasps=[0-9]+ seconds=[0-9.]+ scenes_per_s=[0-9.]+\n8\n")
add_test(NAME crane_sim_render_runs
         COMMAND ${CMAKE_COMMAND} -E env bash -c
                 "'$<TARGET_FILE:crane-sim>' render --seed 4 --out '${CRANE_SIM_SCRATCH}/render' ${CRANE_SIM_ARGS_SH} && ls '${CRANE_SIM_SCRATCH}/render'")
set_tests_properties(crane_sim_render_runs PROPERTIES TIMEOUT 120
  PASS_REGULAR_EXPRESSION "render: seed=4 logs=[0-9]+ grasps=[0-9]+ .*depth_colour.png.*ground_truth.png")
add_test(NAME crane_sim_refuses_inverted_log_range
         COMMAND crane-sim dataset --out ${CRANE_SIM_SCRATCH}/never --scenes 2 --min-logs 5
                 --max-logs 3 ${CRANE_SIM_ARGS})
set_tests_properties(crane_sim_refuses_inverted_log_range PROPERTIES TIMEOUT 120
  PASS_REGULAR_EXPRESSION "crane-sim: --min-logs \\(5\\) must not exceed --max-logs \\(3\\)")
add_test(NAME crane_sim_refuses_bad_camera_config
         COMMAND crane-sim render --out ${CRANE_SIM_SCRATCH}/never
                 --camera ${PROJECT_SOURCE_DIR}/deploy/config/sequencer.yaml)
set_tests_properties(crane_sim_refuses_bad_camera_config PROPERTIES TIMEOUT 120
  PASS_REGULAR_EXPRESSION "crane-sim: .*sequencer.yaml: cell: is not a known key")
add_test(NAME crane_sim_needs_a_subcommand COMMAND crane-sim)
set_tests_properties(crane_sim_needs_a_subcommand PROPERTIES TIMEOUT 120 WILL_FAIL TRUE)

# The world (crane-sim world): outcome rules, world state, the world process. CTest names start
# with the suite's prefix so that `ctest -R sim_outcome` / `-R sim_world` select them.
function(cranepick_sim_gtest name prefix)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  cranepick_target(${name})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} cranepick_build_paths GTest::gtest GTest::gmock
                                        GTest::gtest_main)
  gtest_discover_tests(${name} TEST_PREFIX "${prefix}." DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "${CRANEPICK_TEST_ENV}" TIMEOUT 300)
endfunction()

cranepick_sim_gtest(sim_outcome_test sim_outcome
  SOURCES grasp_outcome_test.cc
  LIBS cranepick_sim_render)

cranepick_sim_gtest(sim_world_test sim_world
  SOURCES world_test.cc
  LIBS cranepick_sim_cell cranepick_plc_emulator)

# crane-sim world as a process: Modbus/TCP and DDS over loopback (domains 150 and 151).
cranepick_sim_gtest(sim_world_process_test sim_world_process
  SOURCES world_process_test.cc
  LIBS cranepick_sim_cell cranepick_messaging cranepick_plc)
add_dependencies(sim_world_process_test crane-sim)

# crane-sim run end to end: graspd, a world and crane-sequencer as real processes on loopback DDS
# (domain 220) and Modbus/TCP, one small pile with the shipped model. It must pick, end, and write
# its report and its resident-set samples, with crane-view serving the page meanwhile (--view) (graspd, world, sequencer: each read while it ran); the
# success rate is the experiment's figure, not judged here.
add_test(NAME crane_sim_run_one_pile
         COMMAND ${CMAKE_COMMAND} -E env bash -c
                 "rm -rf '${CRANE_SIM_SCRATCH}/run' && cd '${PROJECT_SOURCE_DIR}' && '$<TARGET_FILE:crane-sim>' run --runs 1 --max-logs 2 --min-logs 2 --seed 3 --speed 10 --domain 220 --view --view-port 0 --out '${CRANE_SIM_SCRATCH}/run' && ls '${CRANE_SIM_SCRATCH}/run' '${CRANE_SIM_SCRATCH}/run/run-1' && awk -F '\\t' 'NR > 1 && $4 > 0 && $5 > 0 && $6 > 0 && $7 > 0 { n++ } END { print \"rss.tsv rows with all four processes: \" n }' '${CRANE_SIM_SCRATCH}/run/rss.tsv'")
set_tests_properties(crane_sim_run_one_pile PROPERTIES
  ENVIRONMENT "${CRANEPICK_TEST_ENV}"
  TIMEOUT 600
  PASS_REGULAR_EXPRESSION "crane-view: open http://127\\.0\\.0\\.1:[1-9][0-9]*/ in a browser\n.*run 1 ended [^\n]* camera_hz=0\\.[0-9][0-9] [^\n]*\n[^\n]*resident: graspd_warm_kb=[1-9][0-9]* graspd_end_kb=[1-9][0-9]* graspd_growth_kb=-?[0-9]+ graspd_max_kb=[1-9][0-9]* graspd_floor_warm_kb=[1-9][0-9]* graspd_floor_end_kb=[1-9][0-9]* graspd_floor_growth_kb=-?[0-9]+ graspd_floor_median_growth_kb=-?[0-9]+ graspd_rest_growth_kb=-?[0-9]+ graspd_rest_levels=[0-9]+ grasps_after_warmup=[0-9]+ view_warm_kb=[1-9][0-9]* view_end_kb=[1-9][0-9]* view_max_kb=[1-9][0-9]* view_rest_growth_kb=-?[0-9]+ view_rest_levels=[0-9]+ world_growth_max_kb=-?[0-9]+ sequencer_growth_max_kb=-?[0-9]+ samples=rss.tsv\n.*crane-sim: runs=1 attempts=[1-9][0-9]* inaccurate_detection=[0-9]+ physical_failure=[0-9]+ success_rate=[0-9.]+ logs_left=[0-2]\n.*outcomes.svg\nreport.md\nrss.tsv.*attempt-1.png.*sequencer.json.*world.log.*rss.tsv rows with all four processes: [1-9]")

# graspd's depth consumers (checks, 3-D grasp, CoordConv depth) on stereo-rendered scenes.
cranepick_sim_gtest(sim_depth_consumers_test sim_depth_consumers
  SOURCES stereo_depth_consumers_test.cc
  LIBS cranepick_sim_render cranepick_graspd cranepick_detection opencv_imgproc)
