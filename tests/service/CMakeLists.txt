# CTest names are prefixed "service." (ctest -R '^service').

# Messages and their conversions, the DDS wrappers and the wire layout, in one process over
# loopback DDS.
cranepick_gtest(service_test
  SOURCES messages_test.cc dds_test.cc
  LIBS cranepick_service opencv_imgcodecs
  PREFIX "service.")

# graspd and graspctl as real processes over loopback DDS with the shipped model.
cranepick_gtest(graspd_test
  SOURCES graspd_test.cc
  LIBS cranepick_graspd opencv_imgcodecs
  PREFIX "service.")
add_dependencies(graspd_test graspd graspctl crane-sim)
