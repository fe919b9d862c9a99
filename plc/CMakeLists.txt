# The PLC link: Modbus/TCP codec and the crane PC's client (no kinematics in here).
add_library(cranepick_plc modbus.cc registers.cc client.cc)
cranepick_target(cranepick_plc)
target_include_directories(cranepick_plc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_plc PUBLIC Boost::system Threads::Threads)

# The emulated PLC and hydraulic crane: uses the crane model and its stroke maps.
add_library(cranepick_plc_emulator
  emulator/hydraulic_axis.cc
  emulator/plc_core.cc
  emulator/emulator_server.cc)
cranepick_target(cranepick_plc_emulator)
target_link_libraries(cranepick_plc_emulator PUBLIC cranepick_plc cranepick_kinematics cranepick_common)

add_executable(plc-emulator emulator/plc_emulator_main.cc)
cranepick_target(plc-emulator)
target_link_libraries(plc-emulator PRIVATE cranepick_plc_emulator CLI11::CLI11)

add_executable(plc-cli plc_cli_main.cc)
cranepick_target(plc-cli)
target_link_libraries(plc-cli PRIVATE cranepick_plc_emulator CLI11::CLI11)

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
