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

# 16 concurrent clients, valid and malformed requests mixed, against one graspd: no cross-talk,
# nothing lost, graspd alive (bench/load_bench.cc; the latencies it prints are docs' figures).
add_test(NAME service.load_bench_16_clients
         COMMAND ${CMAKE_BINARY_DIR}/bin/load-bench --clients 16 --requests 3 --domain 217)
set_tests_properties(service.load_bench_16_clients PROPERTIES ENVIRONMENT "${CRANEPICK_TEST_ENV}"
  TIMEOUT 600 PASS_REGULAR_EXPRESSION "crosstalk=0 lost=0 graspd=alive")
