#pragma once

// Helpers of the graspd integration tests: scratch directories, crane-sim scenes, graspd and
// graspctl as real processes.

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include "idl/topics.h"
#include "messaging/dds.h"
#include "messaging/detect_client.h"
#include "service/frame_source.h"
#include "tests/test_support.h"

namespace cranepick::service::testing {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using cranepick::testing::TempDir;

struct ProcessResult {
  int exit_code = -1;  ///< -1 when it did not exit normally
  std::string output;  ///< stdout and stderr
};

using Request = cranepick_srv_dds__DetectGrasps_Request_;
using Response = cranepick_srv_dds__DetectGrasps_Response_;

/// A client that writes request samples as they are (to send what messaging::DetectClient would
/// refuse, or many at once without waiting for the replies).
class RawRequester {
 public:
  explicit RawRequester(const dds::Participant& participant)
      : request_topic_(participant, cranepick_srv_dds__DetectGrasps_Request__desc,
                       idl::kDetectRequestTopic),
        reply_topic_(participant, cranepick_srv_dds__DetectGrasps_Response__desc,
                     idl::kDetectReplyTopic),
        writer_(participant, request_topic_, dds::ReliableQos()),
        reader_(participant, reply_topic_, dds::ReliableQos()) {}

  /// Waits until graspd answers: its endpoints matched ours on both sides, which a match seen
  /// from here alone does not prove (a request written before graspd's reader has matched this
  /// writer is lost). Sends a request graspd refuses at once (max_candidates 0) until one is
  /// answered; the refusals are taken here, so Take() sees none of them.
  bool WaitForGraspd(std::chrono::milliseconds timeout = 30s) {
    if (!writer_.WaitForReaders(1, timeout) || !reader_.WaitForWriters(1, timeout)) return false;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    const messaging::EncodedRequest encoded{messaging::DetectRequest{}};
    Request probe = encoded.sample();
    probe.max_candidates = 0;
    for (std::int64_t seq = -1; std::chrono::steady_clock::now() < deadline; --seq) {
      Send(probe, kProbeGuid, seq);
      bool answered = false;
      cranepick::testing::WaitFor(
          [&] {
            reader_.TakeEach([&](const Response& r, const dds_sample_info_t&) {
              if (r.guid == kProbeGuid) {
                answered = true;
                ++probe_replies_;
              } else {
                early_.push_back(messaging::DecodeReply(r));
              }
            });
            return answered;
          },
          1s);
      if (answered) return true;
    }
    return false;
  }

  /// Writes `sample` with `guid`/`seq` and returns at once.
  void Send(Request sample, std::uint64_t guid, std::int64_t seq) {
    sample.guid = guid;
    sample.seq = seq;
    writer_.Write(sample);
  }

  /// Takes the replies that have arrived, in arrival order.
  std::vector<messaging::DetectReply> Take() {
    std::vector<messaging::DetectReply> replies;
    replies.swap(early_);
    reader_.TakeEach([&](const Response& r, const dds_sample_info_t&) {
      if (r.guid != kProbeGuid) {
        replies.push_back(messaging::DecodeReply(r));
      } else {
        ++probe_replies_;
      }
    });
    return replies;
  }

  /// Replies graspd sent to WaitForGraspd's probes so far (they count in its statistics).
  std::uint64_t probe_replies() const { return probe_replies_; }

  /// Sends `sample` and returns the reply to it (nullopt when none came within `timeout`).
  std::optional<messaging::DetectReply> Ask(Request sample, std::uint64_t guid, std::int64_t seq,
                                            std::chrono::milliseconds timeout = 120s) {
    if (!WaitForGraspd()) return std::nullopt;
    Send(sample, guid, seq);
    std::optional<messaging::DetectReply> reply;
    cranepick::testing::WaitFor(
        [&] {
          for (messaging::DetectReply& r : Take()) {
            if (r.guid == guid && r.seq == seq) reply = std::move(r);
          }
          return reply.has_value();
        },
        timeout);
    return reply;
  }

 private:
  dds::Topic request_topic_;
  dds::Topic reply_topic_;
  dds::Writer<Request> writer_;
  dds::Reader<Response> reader_;
  std::vector<messaging::DetectReply> early_;  // taken while probing, not yet returned
  std::uint64_t probe_replies_ = 0;

  static constexpr std::uint64_t kProbeGuid = 0xfeedfacecafef00dULL;
};

/// A unix datagram socket at a fresh path, as systemd's NOTIFY_SOCKET.
class NotifySocket {
 public:
  explicit NotifySocket(const fs::path& path) : path_(path) {
    fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error("socket failed");
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::snprintf(address.sun_path, sizeof address.sun_path, "%s", path.c_str());
    if (bind(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0) {
      throw std::runtime_error("bind failed");
    }
  }
  ~NotifySocket() { close(fd_); }
  NotifySocket(const NotifySocket&) = delete;
  NotifySocket& operator=(const NotifySocket&) = delete;

  /// Receives datagrams until one contains `what`; false after `timeout`.
  bool WaitFor(const std::string& what, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (received_.find(what) == std::string::npos) {
      if (!ReceiveBefore(deadline)) return received_.find(what) != std::string::npos;
    }
    return true;
  }
  const std::string& received() const { return received_; }
  /// Forgets what was received so far, and what is waiting in the socket.
  void Clear() {
    char buffer[4096];
    while (recv(fd_, buffer, sizeof buffer, MSG_DONTWAIT) > 0) {
    }
    received_.clear();
  }
  /// Receives for `duration` and returns how many datagrams contained `what`.
  int Count(const std::string& what, std::chrono::milliseconds duration) {
    const auto deadline = std::chrono::steady_clock::now() + duration;
    int count = 0;
    while (const std::optional<std::string> datagram = ReceiveBefore(deadline)) {
      if (datagram->find(what) != std::string::npos) ++count;
    }
    return count;
  }

 private:
  /// The next datagram (also appended to received()), or nullopt once `deadline` has passed.
  std::optional<std::string> ReceiveBefore(std::chrono::steady_clock::time_point deadline) {
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, static_cast<int>(left.count())) <= 0) continue;
      char buffer[4096];
      const ssize_t n = recv(fd_, buffer, sizeof buffer, 0);
      if (n <= 0) continue;
      std::string datagram(buffer, static_cast<std::size_t>(n));
      received_ += datagram + "\n";
      return datagram;
    }
  }

  fs::path path_;
  int fd_ = -1;
  std::string received_;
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

/// The shipped graspd.yaml with each `edits` pair (a line's text, its replacement) applied and
/// its relative paths made absolute, written to `path`; fails the test when an edit matches
/// nothing.
inline fs::path EditedGraspdConfig(const fs::path& path,
                                   const std::vector<std::pair<std::string, std::string>>& edits) {
  std::string text =
      cranepick::testing::ReadFile(cranepick::testing::RepoFile("deploy/config/graspd.yaml"));
  std::vector<std::pair<std::string, std::string>> all = {
      {"dir: ../../model/weights/default",
       "dir: " + cranepick::testing::RepoFile("model/weights/default").string()},
      {"camera: camera.yaml",
       "camera: " + cranepick::testing::RepoFile("deploy/config/camera.yaml").string()}};
  all.insert(all.end(), edits.begin(), edits.end());
  for (const auto& [from, to] : all) {
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "graspd.yaml has no '" << from << "'";
    if (at != std::string::npos) text.replace(at, from.size(), to);
  }
  std::ofstream(path) << text;
  return path;
}

/// The frame of a scene RenderScene made, read as graspctl --rgb/--depth reads it.
inline detection::RgbdFrame SceneFrame(const fs::path& dir) {
  return ReadFramePair(dir / "rgb.png", dir / "depth.png", dir / "scene.json", {});
}

/// graspd as a child process with the shipped config, in `domain`, logging to `log`.
class GraspdProcess {
 public:
  GraspdProcess(std::uint32_t domain, const std::vector<std::string>& extra, fs::path log,
                const fs::path& config = cranepick::testing::RepoFile("deploy/config/graspd.yaml"))
      : log_(std::move(log)) {
    std::vector<std::string> args = {"--config", config.string(), "--domain",
                                     std::to_string(domain)};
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
