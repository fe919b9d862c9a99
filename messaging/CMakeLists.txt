# The ground floor's DDS side: thin RAII wrappers over the Cyclone DDS C API, the messages and
# their conversions, the camera topic and the detection client. Uses nothing of the
# applications; of detection only its header-only value types (detection/types.h, errors.h),
# the reply's contract, so a DDS client never links the network runtime.
add_library(cranepick_dds dds.cc dds_security.cc dds_security_config.cc)
cranepick_target(cranepick_dds)
target_include_directories(cranepick_dds PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_dds PUBLIC CycloneDDS::ddsc cranepick_common PRIVATE OpenSSL::Crypto)
# Debian's Cyclone DDS keeps its security plugins in a folder of their own, which its dlopen does
# not search: the participant names them by path (docs/security.md).
find_path(CRANEPICK_DDS_SECURITY_PLUGIN_DIR libdds_security_auth.so
  PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/libddsc0debian /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}
  NO_DEFAULT_PATH)
if(NOT CRANEPICK_DDS_SECURITY_PLUGIN_DIR)
  message(FATAL_ERROR "Cyclone DDS security plugins (libdds_security_auth.so) not found: apt install libddsc0debian")
endif()
set_source_files_properties(dds_security.cc PROPERTIES
  COMPILE_DEFINITIONS "CRANEPICK_DDS_SECURITY_PLUGIN_DIR=\"${CRANEPICK_DDS_SECURITY_PLUGIN_DIR}\"")

add_library(cranepick_messaging messages.cc detect_client.cc camera_topic.cc)
cranepick_target(cranepick_messaging)
target_include_directories(cranepick_messaging PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_messaging
  PUBLIC cranepick_dds cranepick_idl cranepick_camera opencv_core
  PRIVATE opencv_imgcodecs)
