# The PLC link: Modbus/TCP codec and the crane PC's client (no kinematics in here).
add_library(cranepick_plc modbus.cc registers.cc client.cc tls.cc)
cranepick_target(cranepick_plc)
target_include_directories(cranepick_plc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_plc PUBLIC cranepick_common Boost::system Threads::Threads OpenSSL::SSL OpenSSL::Crypto)

# The emulated PLC and hydraulic crane; the crane's numbers reach it as AxisSpecs
# (sim/cell/crane_plc.h composes them from the crane model).
add_library(cranepick_plc_emulator
  emulator/hydraulic_axis.cc
  emulator/plc_core.cc
  emulator/emulator_server.cc)
cranepick_target(cranepick_plc_emulator)
target_link_libraries(cranepick_plc_emulator PUBLIC cranepick_plc cranepick_common)

# libFuzzer target for the decoder, built with clang when it is there (the codec has no
# dependencies, so it compiles on its own).
find_program(CRANEPICK_CLANGXX NAMES clang++ clang++-14)
if(CRANEPICK_CLANGXX)
  set(CRANEPICK_FUZZER ${CMAKE_BINARY_DIR}/bin/modbus-fuzz)
  add_custom_command(
    OUTPUT ${CRANEPICK_FUZZER}
    COMMAND ${CRANEPICK_CLANGXX} -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined
            -I${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/modbus_fuzz.cc
            ${CMAKE_CURRENT_SOURCE_DIR}/modbus.cc -o ${CRANEPICK_FUZZER}
    DEPENDS fuzz/modbus_fuzz.cc modbus.cc modbus.h
    COMMENT "Building the Modbus decoder fuzz target with clang")
  add_custom_target(modbus-fuzz ALL DEPENDS ${CRANEPICK_FUZZER})
endif()
