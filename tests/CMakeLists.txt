# Every test may start child processes through tests/test_support.h.
link_libraries(cranepick_process)

foreach(module common camera messaging kinematics plc detection service sequencer view sim deploy security system fuzz)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

# The include half of the layering rule (cmake/layers.txt; links are checked at configure time).
add_test(NAME layering_includes COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check_layers.py)
set_tests_properties(layering_includes PROPERTIES TIMEOUT 60
  PASS_REGULAR_EXPRESSION "check_layers: 0 violation\\(s\\)")

# No test can hang CI: plain `ctest` gives every test without its own TIMEOUT the project's
# default (CMakeLists.txt, DART_TESTING_TIMEOUT).
add_test(NAME ctest_default_timeout
         COMMAND grep -qx "TimeOut: ${DART_TESTING_TIMEOUT}" ${CMAKE_BINARY_DIR}/DartConfiguration.tcl)
set_tests_properties(ctest_default_timeout PROPERTIES TIMEOUT 30)
