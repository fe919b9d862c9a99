#pragma once
/// Where programs look for their files when no flag names them. A developer build runs from the
/// source tree (`deploy/config/…`, `model/weights/default`, relative to the working directory); the
/// installed build (`-DCRANEPICK_INSTALLED_LAYOUT=ON`, the Debian package) reads `/etc/cranepick/…`
/// and `/usr/share/cranepick/model/default` (docs/deploy.md). CMake sets the two folders on
/// install_paths.cc alone, so the choice rebuilds one file.

#include <string>
#include <string_view>

namespace cranepick {

/// The folder of the shipped configuration files.
std::string DefaultConfigDir();
/// The default path of one of them, e.g. DefaultConfig("crane.yaml").
std::string DefaultConfig(std::string_view file);
/// The shipped model's folder.
std::string DefaultModelDir();

}  // namespace cranepick
