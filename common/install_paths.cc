#include "common/install_paths.h"

#ifndef CRANEPICK_CONFIG_DIR
#error \
    "CMake defines CRANEPICK_CONFIG_DIR for this file (CMakeLists.txt, CRANEPICK_INSTALLED_LAYOUT)"
#endif
#ifndef CRANEPICK_MODEL_DIR
#error \
    "CMake defines CRANEPICK_MODEL_DIR for this file (CMakeLists.txt, CRANEPICK_INSTALLED_LAYOUT)"
#endif

namespace cranepick {

std::string DefaultConfigDir() { return CRANEPICK_CONFIG_DIR; }

std::string DefaultConfig(std::string_view file) {
  std::string path = DefaultConfigDir();
  path += '/';
  path += file;
  return path;
}

std::string DefaultModelDir() { return CRANEPICK_MODEL_DIR; }

}  // namespace cranepick
