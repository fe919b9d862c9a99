cranepick_gtest(plc_test
  SOURCES modbus_test.cc registers_test.cc plc_core_test.cc
  LIBS cranepick_plc_emulator)

# Client and emulator over loopback TCP, with real processes for the watchdog case.
cranepick_gtest(plc_link_test SOURCES plc_link_test.cc LIBS cranepick_plc_emulator)
add_dependencies(plc_link_test plc-cli)
