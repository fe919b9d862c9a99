#pragma once
/// Where programs look for their files when no flag names them. A developer build runs from the
/// source tree (`deploy/config/…`, `model/weights/default`, relative to the working directory); the
/// installed build (`-DCRANEPICK_INSTALLED_LAYOUT=ON`, the Debian package) reads `/etc/cranepick/…`
/// and `/usr/share/cranepick/model/default` (docs/deploy.md). CMake defines both macros.

#include <string>
#include <string_view>

#ifndef CRANEPICK_CONFIG_DIR
#define CRANEPICK_CONFIG_DIR "deploy/config"
#endif
#ifndef CRANEPICK_MODEL_DIR
#define CRANEPICK_MODEL_DIR "model/weights/default"
#endif

namespace cranepick {

inline constexpr std::string_view kDefaultConfigDir = CRANEPICK_CONFIG_DIR;
inline constexpr std::string_view kDefaultModelDir = CRANEPICK_MODEL_DIR;

/// The default path of one of the shipped configuration files, e.g. DefaultConfig("crane.yaml").
inline std::string DefaultConfig(std::string_view file) {
  std::string path(kDefaultConfigDir);
  path += '/';
  path += file;
  return path;
}

}  // namespace cranepick
