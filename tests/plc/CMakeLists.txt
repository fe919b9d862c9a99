cranepick_gtest(plc_test
  SOURCES modbus_test.cc registers_test.cc plc_core_test.cc
  LIBS cranepick_sim_crane_plc)

# Client and emulator over loopback TCP, with real processes for the watchdog case.
cranepick_gtest(plc_link_test SOURCES plc_link_test.cc LIBS cranepick_sim_crane_plc)
add_dependencies(plc_link_test plc-cli)

# Interoperability with libmodbus, an independent Modbus implementation.
cranepick_gtest(plc_libmodbus_test SOURCES libmodbus_interop_test.cc
  LIBS cranepick_sim_crane_plc PkgConfig::MODBUS)

# A bounded libFuzzer run of the decoder.
if(TARGET modbus-fuzz)
  add_test(NAME modbus_fuzz_bounded
           COMMAND ${CMAKE_BINARY_DIR}/bin/modbus-fuzz -runs=300000 -max_total_time=30
                   -max_len=300 -seed=1)
  set_tests_properties(modbus_fuzz_bounded PROPERTIES ENVIRONMENT "${CRANEPICK_TEST_ENV}"
                       TIMEOUT 120)
endif()

# Modbus/TCP Security: client and emulator over TLS, certificates from cranepick-pki.
cranepick_gtest(plc_tls_test SOURCES plc_tls_test.cc LIBS cranepick_sim_crane_plc)

# Modbus/TCP Security against an independent TLS client: Debian's pymodbus.
add_test(NAME plc.modbus_tls_interop
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/modbus_tls_interop.py ${CMAKE_BINARY_DIR}/bin)
set_tests_properties(plc.modbus_tls_interop PROPERTIES TIMEOUT 300)
