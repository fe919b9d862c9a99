# The crane cell as separate hosts in network namespaces, with faults (docs/reliability.md).
add_test(NAME system.multihost COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/multihost_test.py
  ${CMAKE_BINARY_DIR}/bin)
set_tests_properties(system.multihost PROPERTIES TIMEOUT 1200)
