cranepick_gtest(common_test SOURCES config_test.cc LIBS cranepick_common)
