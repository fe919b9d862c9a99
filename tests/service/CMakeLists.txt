# cranepick_gtest with the CTest names prefixed "service." (ctest -R '^service').
function(service_gtest name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  cranepick_target(${name})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    CRANEPICK_SOURCE_DIR="${CMAKE_SOURCE_DIR}" CRANEPICK_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
  gtest_discover_tests(${name} TEST_PREFIX "service." DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "${CRANEPICK_TEST_ENV}")
endfunction()

# Messages and their conversions, the DDS wrappers and the wire layout, in one process over
# loopback DDS.
service_gtest(service_test
  SOURCES messages_test.cc dds_test.cc
  LIBS cranepick_service opencv_imgcodecs)
