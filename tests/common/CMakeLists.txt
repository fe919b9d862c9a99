cranepick_gtest(common_test SOURCES config_test.cc process_test.cc realtime_test.cc LIBS cranepick_common cranepick_process)
