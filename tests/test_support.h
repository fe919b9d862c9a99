#pragma once

// Helpers shared by cranepick's tests: repository paths and scratch files.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>

namespace cranepick::testing {

/// The repository root (the build defines CRANEPICK_SOURCE_DIR for every test).
inline std::filesystem::path SourceDir() { return CRANEPICK_SOURCE_DIR; }

/// Where the project's executables are built.
inline std::filesystem::path BinDir() { return CRANEPICK_BIN_DIR; }

inline std::filesystem::path RepoFile(const std::string& relative) {
  return SourceDir() / relative;
}

/// A file in a fresh scratch directory that is removed with the object.
class ScratchFile {
 public:
  ScratchFile(const std::string& name, const std::string& contents) {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "cranepick-test-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    dir_ = pattern;
    path_ = dir_ / name;
    std::ofstream(path_) << contents;
  }
  ~ScratchFile() {
    std::error_code ignored;
    std::filesystem::remove_all(dir_, ignored);
  }
  ScratchFile(const ScratchFile&) = delete;
  ScratchFile& operator=(const ScratchFile&) = delete;

  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path dir_;
  std::filesystem::path path_;
};

/// Reads a whole file.
inline std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace cranepick::testing
