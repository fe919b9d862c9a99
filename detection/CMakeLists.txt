# The C++ inference pipeline (DESIGN.md §3 "Model artefact"): OpenCV DNN on the exported
# graphs, with the pre- and post-processing of model/cranepick_model/runtime.py.
add_library(cranepick_detection
  anchors.cc
  boxes.cc
  conv_kernel.cc
  coordconv.cc
  fast_convolution.cc
  graph_io.cc
  grasp_rerank.cc
  manifest.cc
  mask_refiner.cc
  pipeline.cc
  roi_align.cc
  sanity_checks.cc)
cranepick_target(cranepick_detection)
target_include_directories(cranepick_detection PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cranepick_detection
  PUBLIC cranepick_camera Eigen3::Eigen opencv_core
  PRIVATE opencv_imgproc opencv_dnn nlohmann_json::nlohmann_json)
