# The DDS contract (DESIGN.md §3): IDL compiled to C types and type descriptors by Cyclone's idlc
# (Debian ships idlc in cyclonedds-tools and exports no CycloneDDS::idlc target, so idlc_generate
# finds the program). Consumers include "cranepick_idl/<File>.h" and "idl/topics.h".
set(CRANEPICK_IDL_FILES
  cranepick_idl/Common.idl
  cranepick_idl/RgbdFrame.idl
  cranepick_idl/DetectGrasps.idl
  cranepick_idl/GraspdStatus.idl
  cranepick_idl/CraneState.idl
  cranepick_idl/WorldEvent.idl)

idlc_generate(TARGET cranepick_idl_generated
  FILES ${CRANEPICK_IDL_FILES}
  BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR}
  INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/cranepick_idl
  WARNINGS no-implicit-extensibility)

# idlc_generate makes an INTERFACE library whose generated sources would be compiled again into
# every consumer; one static library compiles them once.
add_library(cranepick_idl STATIC)
target_link_libraries(cranepick_idl PRIVATE cranepick_idl_generated PUBLIC CycloneDDS::ddsc)
# The generated headers are included as system headers: warnings and clang-tidy are for our code.
target_include_directories(cranepick_idl SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(cranepick_idl PUBLIC ${PROJECT_SOURCE_DIR})
set_target_properties(cranepick_idl PROPERTIES LINKER_LANGUAGE C)
