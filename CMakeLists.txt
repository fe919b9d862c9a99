cmake_minimum_required(VERSION 3.25)
project(cranepick VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

# Compiles go through ccache when it is installed (scripts/bootstrap installs it): the three builds
# of a CI run (build/, the sanitizer build, the package build) are mostly the same objects as the
# last run's. base_dir makes the keys independent of where the checkout lies; hash_dir off lets a
# fresh clone reuse objects compiled in another checkout (their debug info then names that
# checkout's build folder). docs/architecture.md "Lint and the CI budget".
option(CRANEPICK_CCACHE "compile through ccache when it is installed" ON)
if(CRANEPICK_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(CRANEPICK_CCACHE_PROGRAM ccache)
  # ccache fails the compile when it cannot write its cache (a HOME nobody may write): then the
  # build compiles directly, and says so.
  if(CRANEPICK_CCACHE_PROGRAM)
    execute_process(COMMAND ${CRANEPICK_CCACHE_PROGRAM} --get-config cache_dir
                    OUTPUT_VARIABLE ccache_dir OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE failed)
    if(NOT failed)
      execute_process(COMMAND ${CMAKE_COMMAND} -E make_directory ${ccache_dir} RESULT_VARIABLE failed)
    endif()
    if(NOT failed)
      execute_process(COMMAND ${CMAKE_COMMAND} -E touch ${ccache_dir}/.cranepick-probe
                      RESULT_VARIABLE failed)
    endif()
    if(failed)
      message(STATUS "ccache: its cache '${ccache_dir}' is not writable; compiling without it")
      unset(CRANEPICK_CCACHE_PROGRAM)
      unset(CRANEPICK_CCACHE_PROGRAM CACHE)
    endif()
  endif()
  if(CRANEPICK_CCACHE_PROGRAM)
    set(launcher ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} CCACHE_NOHASHDIR=true
                 ${CRANEPICK_CCACHE_PROGRAM})
    set(CMAKE_C_COMPILER_LAUNCHER ${launcher})
    set(CMAKE_CXX_COMPILER_LAUNCHER ${launcher})
  endif()
endif()

# Every executable of the project lands in build/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

# CRANEPICK_INSTALLED_LAYOUT: programs default to /etc/cranepick and /usr/share/cranepick instead of
# the source tree's deploy/config and model/weights (the Debian package sets it; docs/deploy.md).
option(CRANEPICK_INSTALLED_LAYOUT "default paths of an installed system" OFF)
# CRANEPICK_BUILD_TESTS: the unit and process tests (off in the package build: `make test` runs them).
option(CRANEPICK_BUILD_TESTS "build the tests" ON)
include(GNUInstallDirs)
if(CRANEPICK_INSTALLED_LAYOUT)
  set(CRANEPICK_CONFIG_DIR ${CMAKE_INSTALL_FULL_SYSCONFDIR}/cranepick)
  set(CRANEPICK_MODEL_DIR ${CMAKE_INSTALL_FULL_DATADIR}/cranepick/model/default)
else()
  set(CRANEPICK_CONFIG_DIR deploy/config)
  set(CRANEPICK_MODEL_DIR model/weights/default)
endif()

# The sanitizer build (scripts/sanitize, `make sanitize`): AddressSanitizer and
# UndefinedBehaviorSanitizer in every cranepick object, every finding fatal.
option(CRANEPICK_SANITIZE "build with -fsanitize=address,undefined, findings fatal" OFF)
if(CRANEPICK_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    # Coverage for the fuzz targets (tests/fuzz) inside the libraries they call.
    add_compile_options(-fsanitize=fuzzer-no-link)
  endif()
endif()

include(cmake/Dependencies.cmake)
include(cmake/CranepickTargets.cmake)

# Every test is bounded: a test without its own TIMEOUT property gets this one (DartConfiguration's
# TimeOut, which plain `ctest` reads), so a hang fails in minutes instead of holding CI.
set(DART_TESTING_TIMEOUT 300 CACHE STRING "default CTest timeout of a test without its own, s")
include(CTest)

# Libraries first, in dependency order (idl, kinematics, plc and detection know nothing of each
# other; service, sequencer and sim compose them), then benches and tests.
foreach(module common camera idl messaging kinematics plc detection service sequencer view sim)
  if(EXISTS ${PROJECT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
add_subdirectory(bench)
if(CRANEPICK_BUILD_TESTS)
  add_subdirectory(tests)
endif()

include(cmake/Layers.cmake)
cranepick_check_layers()
include(cmake/Install.cmake)
