# The install rules and the systemd units (docs/deploy.md). The package build and the clean install
# in a fresh Debian root are `make deb` and `make install-test` (too slow for every `make test`).
add_test(NAME deploy_units COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_units.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/bin)
set_tests_properties(deploy_units PROPERTIES TIMEOUT 120 PASS_REGULAR_EXPRESSION "check_units: ok")
add_test(NAME deploy_staging COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_staging.sh ${CMAKE_BINARY_DIR})
set_tests_properties(deploy_staging PROPERTIES TIMEOUT 300 PASS_REGULAR_EXPRESSION "check_staging: ok")
