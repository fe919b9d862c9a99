#pragma once

/// @file
/// A fresh directory under the system's temporary one, removed with everything in it when the
/// object goes: the scratch space of tests and benches.

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <system_error>

namespace cranepick {

class TempDir {
 public:
  /// Makes `<tmp>/<prefix>-XXXXXX`; throws std::runtime_error naming it and the reason when it
  /// cannot.
  explicit TempDir(const std::string& prefix = "cranepick") {
    std::string pattern = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
    if (mkdtemp(pattern.data()) == nullptr) {
      throw std::runtime_error("cannot make a scratch directory " + pattern + ": " +
                               std::strerror(errno));
    }
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

}  // namespace cranepick
