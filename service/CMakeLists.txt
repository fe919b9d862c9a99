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

# graspd's parts: configuration, frame sources, the server, systemd notification and logging,
# and graspctl's printing and overlay.
add_library(cranepick_graspd
  graspd_config.cc frame_source.cc graspd.cc systemd.cc overlay.cc reply_print.cc)
cranepick_target(cranepick_graspd)
target_link_libraries(cranepick_graspd
  PUBLIC cranepick_service cranepick_common nlohmann_json::nlohmann_json
  PRIVATE cranepick_sim cranepick_datasets PkgConfig::SYSTEMD opencv_imgproc opencv_imgcodecs
          Threads::Threads)

add_executable(graspd graspd_main.cc)
cranepick_target(graspd)
target_link_libraries(graspd PRIVATE cranepick_graspd CLI11::CLI11)

add_executable(graspctl graspctl_main.cc)
cranepick_target(graspctl)
target_link_libraries(graspctl PRIVATE cranepick_graspd CLI11::CLI11 opencv_imgcodecs)
