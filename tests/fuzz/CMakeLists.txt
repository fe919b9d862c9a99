# libFuzzer targets over the parsers of untrusted input, built only in the sanitizer build
# (scripts/sanitize: clang, CRANEPICK_SANITIZE=ON), which runs each for a bounded time on its
# corpus under tests/fuzz/corpus/. The Modbus codec's target is plc/fuzz (built in every build).
if(CRANEPICK_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  foreach(target config request manifest)
    add_executable(${target}-fuzz ${target}_fuzz.cc)
    cranepick_target(${target}-fuzz)
    target_compile_options(${target}-fuzz PRIVATE -fsanitize=fuzzer)
    target_link_options(${target}-fuzz PRIVATE -fsanitize=fuzzer)
    target_link_libraries(${target}-fuzz PRIVATE cranepick_build_paths)
  endforeach()
  target_link_libraries(config-fuzz PRIVATE cranepick_sequencer cranepick_camera cranepick_kinematics)
  target_link_libraries(request-fuzz PRIVATE cranepick_messaging)
  # The manifest parser alone (not the OpenCV-heavy pipeline it belongs to): its two sources.
  target_sources(manifest-fuzz PRIVATE ${PROJECT_SOURCE_DIR}/detection/manifest.cc
                                       ${PROJECT_SOURCE_DIR}/detection/coordconv.cc)
  target_include_directories(manifest-fuzz PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(manifest-fuzz PRIVATE opencv_core nlohmann_json::nlohmann_json)
endif()
