# crane-view: its model (what the page shows) and its web side against real sockets; the page
# itself in headless Chromium against a live cell (view_page_test.py).
add_executable(view_test view_model_test.cc view_server_test.cc replay_test.cc)
cranepick_target(view_test)
target_link_libraries(view_test PRIVATE cranepick_view cranepick_plc cranepick_graspd cranepick_build_paths
                      GTest::gtest GTest::gmock GTest::gtest_main nlohmann_json::nlohmann_json)
gtest_discover_tests(view_test TEST_PREFIX "view." DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT "${CRANEPICK_TEST_ENV}" TIMEOUT 120)

# The page in headless Chromium against a live world, graspd, crane-view and sequencer (domain
# 191); skips (loudly) without Debian's chromium and chromium-driver. Screenshot: crane-view.png.
add_test(NAME view.page COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/view_page_test.py
  ${CMAKE_BINARY_DIR}/bin ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(view.page PROPERTIES TIMEOUT 420 ENVIRONMENT "${CRANEPICK_TEST_ENV}")

# Without an identity on a profile that is not loopback-only, crane-view refuses to start (as
# graspd does) before it creates a participant: nothing is sent on the crane LAN's interface.
add_test(NAME view.refuses_open_dds_off_loopback
         COMMAND bash -c "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/deploy/cyclonedds/crane-lan.xml '$<TARGET_FILE:crane-view>' --config '${PROJECT_SOURCE_DIR}/deploy/config/view.yaml' --port 0 2>&1; echo exit=$?")
set_tests_properties(view.refuses_open_dds_off_loopback PROPERTIES TIMEOUT 30
  PASS_REGULAR_EXPRESSION "crane-view refuses to run without DDS Security on the DDS profile[^\n]*crane-lan\\.xml[^\n]*\nexit=1")
