# Thin RAII wrappers over the Cyclone DDS C API.
add_library(cranepick_dds dds.cc)
cranepick_target(cranepick_dds)
target_include_directories(cranepick_dds PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_dds PUBLIC CycloneDDS::ddsc)

# The detection service's messages, client and camera topic (graspctl, the sequencer, the world
# and detect-bench use these).
add_library(cranepick_service messages.cc detect_client.cc camera_topic.cc)
cranepick_target(cranepick_service)
target_include_directories(cranepick_service PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_service
  PUBLIC cranepick_dds cranepick_idl cranepick_detection opencv_core
  PRIVATE opencv_imgcodecs)
