# Helpers that give every cranepick target the same warnings and every test the same environment.

set(CRANEPICK_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
                       -Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual)

# cranepick_target(<target>): the project's compile options for one of its own targets.
function(cranepick_target target)
  target_compile_options(${target} PRIVATE ${CRANEPICK_WARNINGS})
  target_compile_features(${target} PUBLIC cxx_std_20)
endfunction()

# Where this build tree is, for tests and benches (tests/build_paths.h): the two absolute paths are
# compiled into this one object only, so that every other object's compile line is the same in
# any clone, and a clone in another folder takes those objects from ccache (whose base_dir rewrites
# the paths of a compile line's options, not the values of its definitions).
add_library(cranepick_build_paths STATIC ${PROJECT_SOURCE_DIR}/tests/build_paths.cc)
cranepick_target(cranepick_build_paths)
target_include_directories(cranepick_build_paths PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(cranepick_build_paths PRIVATE
  CRANEPICK_SOURCE_DIR="${CMAKE_SOURCE_DIR}" CRANEPICK_BIN_DIR="${CMAKE_BINARY_DIR}/bin")

# Every test talks DDS over loopback only (DESIGN.md §4).
set(CRANEPICK_TEST_ENV "CYCLONEDDS_URI=file://${CMAKE_SOURCE_DIR}/deploy/cyclonedds/loopback.xml")

include(GoogleTest)

# cranepick_gtest(<name> SOURCES ... LIBS ... [PREFIX p]): one GoogleTest executable, its tests in
# CTest (named p<Suite>.<Test> with a PREFIX).
function(cranepick_gtest name)
  cmake_parse_arguments(ARG "" "PREFIX" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  cranepick_target(${name})
  # Tests find the repository's files and the project's binaries through cranepick_build_paths.
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} cranepick_build_paths GTest::gtest GTest::gmock
                                        GTest::gtest_main)
  # Every test is bounded: a hang fails after 300 s instead of holding CI for its whole limit.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_PREFIX "${ARG_PREFIX}"
                       PROPERTIES ENVIRONMENT "${CRANEPICK_TEST_ENV}" TIMEOUT 300)
endfunction()
