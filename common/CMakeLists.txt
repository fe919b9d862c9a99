add_library(cranepick_common config.cc install_paths.cc realtime.cc)
# The default folders (CMakeLists.txt, CRANEPICK_INSTALLED_LAYOUT) on this one file only.
set_source_files_properties(install_paths.cc PROPERTIES COMPILE_DEFINITIONS
  "CRANEPICK_CONFIG_DIR=\"${CRANEPICK_CONFIG_DIR}\";CRANEPICK_MODEL_DIR=\"${CRANEPICK_MODEL_DIR}\"")
cranepick_target(cranepick_common)
target_include_directories(cranepick_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_common PUBLIC yaml-cpp)

# Child processes (posix_spawn) for crane-sim run, the benches and the tests.
add_library(cranepick_process process.cc)
cranepick_target(cranepick_process)
target_include_directories(cranepick_process PUBLIC ${PROJECT_SOURCE_DIR})
