#pragma once

/// @file
/// Child processes (crane-sim run's world, graspd and crane-sequencer; the benches' and the tests'
/// programs): started with posix_spawn, output to a log file, ended only by their own PID.

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <sys/types.h>

namespace cranepick {

/// How a ChildProcess is started and ended.
struct ChildOptions {
  /// NAME=value additions on top of this process's environment.
  std::vector<std::string> environment;
  /// Looks the program up in PATH when its name has no slash (posix_spawnp).
  bool search_path = false;
  /// Its stdin and stdout are pipes to this process (input(), output()); only stderr goes to the
  /// log. Without, stdout and stderr both go to the log.
  bool pipes = false;
  /// Destroying a running child sends SIGTERM and waits up to this long before SIGKILL; zero
  /// sends SIGKILL at once.
  std::chrono::milliseconds destroy_grace{2000};
};

/// One child process. Destroying one that still runs ends it (ChildOptions::destroy_grace): a run
/// that is aborted leaves nothing behind.
class ChildProcess final {
 public:
  /// Starts `program` with `args`; `log` (created or truncated) takes its output. Throws
  /// std::runtime_error naming the program when it cannot be started.
  ChildProcess(const std::filesystem::path& program, const std::vector<std::string>& args,
               const std::filesystem::path& log, const ChildOptions& options = {});
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const { return pid_; }
  const std::filesystem::path& log() const { return log_; }
  /// With ChildOptions::pipes: the child's stdin and stdout; null otherwise.
  FILE* input() const { return input_; }
  FILE* output() const { return output_; }

  /// Sends `signal` to it.
  void Signal(int signal) const;

  /// Whether it still runs (reaps it when it has exited).
  bool Running();

  /// Waits up to `timeout` for the exit; the exit code (128 + signal number when a signal ended
  /// it), or nullopt when it still runs.
  std::optional<int> WaitFor(std::chrono::milliseconds timeout);

  /// Waits for the exit, at most `timeout`; the exit code as WaitFor's. A child still running then
  /// is killed (SIGKILL, reaped) and std::runtime_error says which program did not exit: no wait
  /// on a child is unbounded.
  int Wait(std::chrono::milliseconds timeout = std::chrono::minutes(2));

  /// The raw waitpid status of the exit (0 while it runs).
  int wait_status() const { return wait_status_; }

  /// SIGTERM, then SIGKILL when it has not exited after `grace`; returns the exit code.
  int Stop(std::chrono::milliseconds grace = std::chrono::milliseconds(5000));

  /// SIGKILL when it still runs, and reaps it; returns the exit code.
  int Kill();

 private:
  void Reaped(int status);

  pid_t pid_ = -1;
  std::string program_;
  std::filesystem::path log_;
  std::chrono::milliseconds destroy_grace_;
  FILE* input_ = nullptr;
  FILE* output_ = nullptr;
  std::optional<int> exit_code_;
  int wait_status_ = 0;
};

/// Polls `log` until a line containing `marker` appears, `process` exits or `timeout` passes;
/// returns that line. Throws std::runtime_error naming the program's log when it does not appear.
std::string WaitForLine(ChildProcess& process, const std::string& marker,
                        std::chrono::milliseconds timeout);

/// The resident set of process `pid` in kB (VmRSS of /proc/PID/status); nullopt when the process
/// is gone or the line cannot be read. For soak figures.
std::optional<long> ResidentKb(pid_t pid);

/// A TCP port on 127.0.0.1 that is free now (bound to port 0 and released), for a child server.
int FreeLoopbackPort();

}  // namespace cranepick
