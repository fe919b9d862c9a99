# The detection runtime: unit tests against the Python reference's vectors, and parity of the
# whole pipeline with model/cranepick_model/infer.py on fixture scenes (tests/data/detection).
cranepick_gtest(detection_test
  PREFIX detection.
  SOURCES
    coordconv_test.cc
    fast_convolution_test.cc
    geometry_vectors_test.cc
    grasp_rerank_test.cc
    mask_refiner_test.cc
    parity_test.cc
    pipeline_test.cc
    sanity_checks_test.cc
  LIBS cranepick_detection opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)
