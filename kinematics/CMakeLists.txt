add_library(cranepick_kinematics
  crane_model.cc
  cylinder_map.cc
  forward_kinematics.cc
  ik_solver.cc
  waypoints.cc)
cranepick_target(cranepick_kinematics)
target_include_directories(cranepick_kinematics PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_kinematics PUBLIC cranepick_common Eigen3::Eigen PRIVATE NLopt::nlopt)

add_executable(crane-plan crane_plan_main.cc)
cranepick_target(crane-plan)
target_link_libraries(crane-plan PRIVATE cranepick_kinematics CLI11::CLI11)

add_executable(crane-draw crane_draw_main.cc)
cranepick_target(crane-draw)
target_link_libraries(crane-draw PRIVATE cranepick_kinematics CLI11::CLI11)
