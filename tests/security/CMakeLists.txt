# DDS Security and Modbus/TCP Security between real processes (docs/security.md).
add_executable(dds-inject dds_inject.cc)
cranepick_target(dds-inject)
target_link_libraries(dds-inject PRIVATE cranepick_messaging cranepick_idl CLI11::CLI11)

add_test(NAME security.dds COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/dds_security_test.py
  ${CMAKE_BINARY_DIR}/bin)
set_tests_properties(security.dds PROPERTIES TIMEOUT 900)
