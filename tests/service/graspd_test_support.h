#pragma once

// Helpers of the graspd integration tests: scratch directories, crane-sim scenes, graspd and
// graspctl as real processes.

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace cranepick::service::testing {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using cranepick::testing::TempDir;

struct ProcessResult {
  int exit_code = -1;  ///< -1 when it did not exit normally
  std::string output;  ///< stdout and stderr
};

/// Runs `program` to its end.
inline ProcessResult RunProcess(const fs::path& program, const std::vector<std::string>& args,
                                const fs::path& log) {
  cranepick::testing::ChildProcess child(program, args, log);
  const int status = child.Wait();
  ProcessResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.output = cranepick::testing::ReadFile(log);
  return result;
}

/// Renders one crane-sim scene (rgb.png, depth.png, scene.json, ...) into `dir`.
inline void RenderScene(const fs::path& dir, int seed) {
  const ProcessResult render =
      RunProcess(cranepick::testing::BinDir() / "crane-sim",
                 {"render", "--out", dir.string(), "--seed", std::to_string(seed), "--min-logs",
                  "5", "--max-logs", "9", "--camera",
                  cranepick::testing::RepoFile("deploy/config/camera.yaml").string(), "--sequencer",
                  cranepick::testing::RepoFile("deploy/config/sequencer.yaml").string()},
                 dir.string() + ".log");
  ASSERT_EQ(render.exit_code, 0) << render.output;
  ASSERT_TRUE(fs::exists(dir / "rgb.png"));
}

/// graspd as a child process with the shipped config, in `domain`, logging to `log`.
class GraspdProcess {
 public:
  GraspdProcess(std::uint32_t domain, const std::vector<std::string>& extra, fs::path log)
      : log_(std::move(log)) {
    std::vector<std::string> args = {"--config",
                                     cranepick::testing::RepoFile("deploy/config/graspd.yaml"),
                                     "--domain", std::to_string(domain)};
    args.insert(args.end(), extra.begin(), extra.end());
    child_ = std::make_unique<cranepick::testing::ChildProcess>(
        cranepick::testing::BinDir() / "graspd", args, log_);
  }

  /// Waits until graspd logged that it is ready (model loaded, DDS up); false when it exited
  /// first or `timeout` passed.
  bool WaitReady(std::chrono::milliseconds timeout = 60s) {
    return cranepick::testing::WaitFor(
               [&] { return Log().find("ready:") != std::string::npos || !child_->Running(); },
               timeout) &&
           child_->Running();
  }

  std::string Log() const { return cranepick::testing::ReadFile(log_); }
  cranepick::testing::ChildProcess& process() { return *child_; }

  /// Waits for the exit and returns the exit code (-1 when killed by a signal).
  int WaitExit() {
    const int status = child_->Wait();
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

 private:
  fs::path log_;
  std::unique_ptr<cranepick::testing::ChildProcess> child_;
};

}  // namespace cranepick::service::testing
