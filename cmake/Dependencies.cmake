# DESIGN.md §5: every dependency is a Debian 12 package, found here once for the whole tree.

# Runtime.
find_package(CycloneDDS REQUIRED)
find_program(CRANEPICK_IDLC idlc REQUIRED)  # Debian ships idlc in cyclonedds-tools, no CMake target.
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs dnn)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS system)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenSSL 3 REQUIRED)  # DDS Security checks (messaging/dds_security.cc), Modbus/TCP Security
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

# Tests (not in the package build) and benches.
if(CRANEPICK_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)

# KDL is the IK peer of ik-bench only. Its CMake config defines variables but no imported target.
find_package(orocos_kdl REQUIRED)
add_library(cranepick_kdl INTERFACE)
target_include_directories(cranepick_kdl SYSTEM INTERFACE ${orocos_kdl_INCLUDE_DIRS})
find_library(CRANEPICK_KDL_LIBRARY NAMES ${orocos_kdl_LIBRARIES} REQUIRED
             HINTS ${orocos_kdl_LIBRARY_DIRS})
target_link_libraries(cranepick_kdl INTERFACE ${CRANEPICK_KDL_LIBRARY} Eigen3::Eigen)
