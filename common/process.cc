#include "common/process.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <thread>

#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

namespace cranepick {
namespace {

int ExitCode(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

/// This process's environment with `additions` (NAME=value) replacing or extending it.
std::vector<std::string> Environment(const std::vector<std::string>& additions) {
  std::vector<std::string> env;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry(*e);
    const std::string name = entry.substr(0, entry.find('='));
    bool overridden = false;
    for (const std::string& add : additions) overridden |= add.substr(0, add.find('=')) == name;
    if (!overridden) env.push_back(entry);
  }
  env.insert(env.end(), additions.begin(), additions.end());
  return env;
}

std::vector<char*> Pointers(std::vector<std::string>& strings) {
  std::vector<char*> pointers;
  pointers.reserve(strings.size() + 1);
  for (std::string& s : strings) pointers.push_back(s.data());
  pointers.push_back(nullptr);
  return pointers;
}

}  // namespace

ChildProcess::ChildProcess(const std::filesystem::path& program,
                           const std::vector<std::string>& args, const std::filesystem::path& log,
                           const ChildOptions& options)
    : program_(program.string()), log_(log), destroy_grace_(options.destroy_grace) {
  std::vector<std::string> arg_storage = {program.string()};
  arg_storage.insert(arg_storage.end(), args.begin(), args.end());
  const std::vector<char*> argv = Pointers(arg_storage);
  std::vector<std::string> env_storage = Environment(options.environment);
  const std::vector<char*> envp = Pointers(env_storage);

  int to_child[2] = {-1, -1};
  int from_child[2] = {-1, -1};
  const auto close_pipes = [&] {
    for (const int fd : {to_child[0], to_child[1], from_child[0], from_child[1]}) {
      if (fd >= 0) close(fd);
    }
  };
  if (options.pipes && (pipe2(to_child, O_CLOEXEC) != 0 || pipe2(from_child, O_CLOEXEC) != 0)) {
    close_pipes();
    throw std::runtime_error("cannot create pipes for " + program.string());
  }

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (options.pipes) {
    posix_spawn_file_actions_adddup2(&actions, to_child[0], 0);
    posix_spawn_file_actions_adddup2(&actions, from_child[1], 1);
    posix_spawn_file_actions_addopen(&actions, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  } else {
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
  }
  // The child starts with no signal blocked and every signal at its default action, whatever the
  // parent does with them (a parent that takes SIGTERM with sigtimedwait blocks it, and a blocked
  // mask survives exec: Stop() would then not stop the child).
  posix_spawnattr_t attributes;
  posix_spawnattr_init(&attributes);
  sigset_t none, all;
  sigemptyset(&none);
  sigfillset(&all);
  posix_spawnattr_setsigmask(&attributes, &none);
  posix_spawnattr_setsigdefault(&attributes, &all);
  posix_spawnattr_setflags(&attributes, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
  const int rc =
      options.search_path
          ? posix_spawnp(&pid_, program.c_str(), &actions, &attributes, argv.data(), envp.data())
          : posix_spawn(&pid_, program.c_str(), &actions, &attributes, argv.data(), envp.data());
  posix_spawnattr_destroy(&attributes);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    pid_ = -1;
    close_pipes();
    throw std::runtime_error("cannot start " + program.string() + ": " + std::strerror(rc));
  }
  if (options.pipes) {
    close(to_child[0]);
    close(from_child[1]);
    input_ = fdopen(to_child[1], "w");
    output_ = fdopen(from_child[0], "r");
  }
}

ChildProcess::~ChildProcess() {
  if (input_ != nullptr) std::fclose(input_);  // end of input: a child reading it ends
  if (output_ != nullptr) std::fclose(output_);
  if (pid_ > 0 && Running()) {
    if (destroy_grace_ > std::chrono::milliseconds::zero()) {
      Stop(destroy_grace_);
    } else {
      Kill();
    }
  }
}

void ChildProcess::Signal(int signal) const { kill(pid_, signal); }

void ChildProcess::Reaped(int status) {
  wait_status_ = status;
  exit_code_ = ExitCode(status);
}

bool ChildProcess::Running() {
  if (exit_code_) return false;
  int status = 0;
  const pid_t r = waitpid(pid_, &status, WNOHANG);
  if (r == pid_) Reaped(status);
  return !exit_code_;
}

std::optional<int> ChildProcess::WaitFor(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (Running()) {
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return exit_code_;
}

int ChildProcess::Wait(std::chrono::milliseconds timeout) {
  if (const std::optional<int> code = WaitFor(timeout)) return *code;
  Kill();
  throw std::runtime_error(program_ + " (pid " + std::to_string(pid_) + ") did not exit within " +
                           std::to_string(timeout.count()) + " ms; killed (log: " + log_.string() +
                           ")");
}

int ChildProcess::Stop(std::chrono::milliseconds grace) {
  if (Running()) {
    kill(pid_, SIGTERM);
    if (!WaitFor(grace)) return Kill();
  }
  return *exit_code_;
}

int ChildProcess::Kill() {
  if (Running()) {
    kill(pid_, SIGKILL);
    return Wait();
  }
  return *exit_code_;
}

std::string WaitForLine(ChildProcess& process, const std::string& marker,
                        std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    std::ifstream in(process.log());
    for (std::string line; std::getline(in, line);) {
      if (line.find(marker) != std::string::npos) return line;
    }
    if (!process.Running()) {
      throw std::runtime_error(process.log().string() + ": the process exited before printing '" +
                               marker + "'");
    }
    if (std::chrono::steady_clock::now() >= deadline) {
      throw std::runtime_error(process.log().string() + ": no '" + marker + "' within " +
                               std::to_string(timeout.count()) + " ms");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

std::optional<long> ResidentKb(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    long kb = 0;
    if (std::sscanf(line.c_str(), "VmRSS: %ld kB", &kb) == 1) return kb;
  }
  return std::nullopt;  // gone, or a kernel thread (no VmRSS)
}

int FreeLoopbackPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  socklen_t length = sizeof address;
  if (bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
    const std::string error = std::strerror(errno);
    close(fd);
    throw std::runtime_error("cannot find a free port on 127.0.0.1: " + error);
  }
  close(fd);
  return ntohs(address.sin_port);
}

}  // namespace cranepick
