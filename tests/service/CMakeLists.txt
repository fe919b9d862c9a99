# CTest names are prefixed "service." (ctest -R '^service').

# graspd's configuration, frame sources, overlay and printing.
cranepick_gtest(service_test
  SOURCES graspd_parts_test.cc
  LIBS cranepick_graspd opencv_imgcodecs opencv_imgproc
  PREFIX "service.")
add_dependencies(service_test crane-sim)

# graspd and graspctl as real processes over loopback DDS with the shipped model.
cranepick_gtest(graspd_test
  SOURCES graspd_test.cc
  LIBS cranepick_graspd opencv_imgcodecs
  PREFIX "service.")
add_dependencies(graspd_test graspd graspctl crane-sim)

# graspd under faults (docs/reliability.md): queue full, SIGTERM with requests queued, a stuck
# frame read against the watchdog, frames from the wrong camera, stale or stopped.
cranepick_gtest(graspd_fault_test
  SOURCES graspd_fault_test.cc
  LIBS cranepick_graspd opencv_imgcodecs
  PREFIX "service.")
add_dependencies(graspd_fault_test graspd crane-sim)
