cranepick_gtest(plc_test
  SOURCES modbus_test.cc registers_test.cc plc_core_test.cc
  LIBS cranepick_plc_emulator)
