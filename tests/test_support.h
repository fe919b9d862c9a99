#pragma once

// Helpers shared by cranepick's tests: repository paths, scratch files, child processes.

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <signal.h>
#include <sys/wait.h>

#include "common/process.h"
#include "common/temp_dir.h"
#include "tests/build_paths.h"

namespace cranepick::testing {

/// The repository root, and where the project's executables are built (tests/build_paths.h).
using build_tree::BinDir;
using build_tree::SourceDir;

inline std::filesystem::path RepoFile(const std::string& relative) {
  return SourceDir() / relative;
}

/// A fresh directory, removed with the object.
class TempDir : public cranepick::TempDir {
 public:
  TempDir() : cranepick::TempDir("cranepick-test") {}
};

/// A file in a fresh scratch directory that is removed with the object.
class ScratchFile {
 public:
  ScratchFile(const std::string& name, const std::string& contents) : path_(dir_ / name) {
    std::ofstream(path_) << contents;
  }

  const std::filesystem::path& path() const { return path_; }

 private:
  TempDir dir_;
  std::filesystem::path path_;
};

/// Reads a whole file.
inline std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// A child process the test starts (cranepick::ChildProcess) and ends by its PID: SIGKILL on
/// destruction if it still runs.
class ChildProcess {
 public:
  /// Starts `program` with `args`; stdout and stderr go to `log` (a file path).
  ChildProcess(const std::filesystem::path& program, const std::vector<std::string>& args,
               const std::filesystem::path& log)
      : child_(program, args, log,
               {.environment = {},
                .search_path = false,
                .pipes = false,
                .destroy_grace = std::chrono::milliseconds::zero()}) {}

  pid_t pid() const { return child_.pid(); }
  void Signal(int signal) const { child_.Signal(signal); }
  bool Running() { return child_.Running(); }
  /// Waits for the exit and returns the raw wait status.
  int Wait() {
    child_.Wait();
    return child_.wait_status();
  }

 private:
  cranepick::ChildProcess child_;
};

/// Polls `condition` every few milliseconds until it holds or `timeout` passes.
template <typename Condition>
bool WaitFor(Condition condition, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return condition();
}

}  // namespace cranepick::testing
