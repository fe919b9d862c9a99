# crane-view: its model (what the page shows) and its web side against real sockets; the page
# itself in headless Chromium against a live cell (view_page_test.py).
add_executable(view_test view_model_test.cc view_server_test.cc)
cranepick_target(view_test)
target_link_libraries(view_test PRIVATE cranepick_view cranepick_plc GTest::gtest GTest::gmock GTest::gtest_main
                      nlohmann_json::nlohmann_json)
target_compile_definitions(view_test PRIVATE CRANEPICK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                            CRANEPICK_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
gtest_discover_tests(view_test TEST_PREFIX "view." DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT "${CRANEPICK_TEST_ENV}" TIMEOUT 120)
