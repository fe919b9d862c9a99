add_subdirectory(common)
add_subdirectory(kinematics)
add_subdirectory(plc)
add_subdirectory(sim)
