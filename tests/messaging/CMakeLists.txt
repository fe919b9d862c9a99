cranepick_gtest(messaging_test
  SOURCES messages_test.cc dds_test.cc dds_security_test.cc
  LIBS cranepick_messaging opencv_imgcodecs opencv_imgproc
  PREFIX "messaging.")
